"""The compiled full-output LFNI of the n >= 4 models (kernels.lfni_general, issue 23) against the NumPy path.

Bit for bit: E(S), EX/EY/EZ, LFNI, arg-min and reason codes of ``local_indices`` under both backends,
the kernel's elimination against the GFNI kernels' (kernels.lfni.counterpart_errors_T) and the
reference's on arrays (general_indices.counterpart_errors_gj_T), singular, undefined and non-finite rows
included; the distance-leg rows against kinematics.legs_T / inverse_jacobian_T. Independently: the
elimination's E(S) against LAPACK's inverse (1e-10), and the derived motion of a platform without
constraining legs against its description's frames.
"""

import numpy as np
import pytest

from bitwise import bit_equal as equal

import redkin
from redkin.analysis import general_indices, indices, kinematics
from redkin.core.linalg import SINGULAR_RTOL
from redkin.kernels import set_backend, set_threads
from redkin.kernels.backend import readonly
from redkin.kernels.tables import kernel_tables

pytest.importorskip("numba")


@pytest.fixture(autouse=True)
def _restore_backend():
    yield
    set_backend(None)
    set_threads(None)


def poses(model, rng, count=600):
    """Poses of the box and beyond it (stroke violations), the nominal pose repeated."""
    ws = model.workspace
    span = np.asarray(ws.upper) - np.asarray(ws.lower)
    P = rng.uniform(np.asarray(ws.lower) - 0.6 * span, np.asarray(ws.upper) + 0.6 * span, size=(count, model.n))
    P[:3] = model.nominal_pose()
    return P


def singular_rows(J_b):
    """Poses 0-4 made singular or undefined: legs 1 and 2 equal, leg 2 zero, the last leg NaN, an inf
    entry, every leg the same row (every counterpart singular)."""
    J_b = J_b.copy()
    J_b[1, :, 0] = J_b[0, :, 0]
    J_b[1, :, 1] = 0.0
    J_b[-1, :, 2] = np.nan
    J_b[0, 1, 3] = np.inf
    J_b[:, :, 4] = J_b[0, :, 4]
    return J_b


def kernel(J_b, J_t, theta, subsets, known=None):
    from redkin.kernels.lfni_general import counterpart_indices_T

    N, s = J_b.shape[2], len(subsets)
    out = (np.empty((N, s)), np.empty((N, s, 3)), np.empty(N), np.empty(N, np.intp), np.empty(N, np.int8))
    known = np.zeros(N, np.int8) if known is None else known
    counterpart_indices_T(*readonly(J_b, J_t, *kernel_tables(theta, subsets), SINGULAR_RTOL, known), *out)  # the drivers' signature
    return out


@pytest.mark.parametrize("name", ["6-UPS+1", "hexa8"])
def test_local_indices_bit_for_bit(name, rng):
    """The full output of both backends, unreachable poses (stroke) among them."""
    model = redkin.load_model(name)
    assert_backends_agree(model, poses(model, rng))


def assert_backends_agree(model, P):
    """local_indices of both backends bit for bit, at poses P that include unreachable ones."""
    out = []
    for backend in ("numpy", "numba"):
        set_backend(backend)
        out.append(redkin.local_indices(model, P))
    ref, new = out
    for key in ("E", "E_dir", "lfni", "argmin", "reason_code"):
        assert equal(getattr(ref, key), getattr(new, key)), key
    assert (ref.reason_code != 0).any() and (ref.reason_code == 0).any()


def test_blocks_shared_among_threads_bit_for_bit(rng, monkeypatch):
    """6-UPS+1 in blocks (the last one short) shared between two threads, each its NumPy state and compiled
    counterparts: the reference's full output, unreachable poses among them."""
    monkeypatch.setattr(general_indices, "GENERAL_BLOCK", 256)
    monkeypatch.setattr(general_indices, "PARALLEL_MIN_POSES", 512)
    model = redkin.load_model("6-UPS+1")
    set_threads(2)
    assert_backends_agree(model, poses(model, rng, 2501))


def test_explicit_distance_state_bit_for_bit(rng):
    """hexa8 (n = 6, distance legs): the reference's R A and R tool in the compiled kernel's order."""
    model = redkin.load_model("hexa8")
    pT = poses(model, rng, 200).T.copy()
    pT[:, 7] = np.nan
    out = []
    for backend in ("numpy", "numba"):
        set_backend(backend)
        out.append(kinematics.kinematic_state_T(model, pT))
    for key in ("a", "q", "w", "J_b", "t", "tcp", "J_t"):
        assert equal(out[0][key], out[1][key]), key


@pytest.mark.parametrize("name", ["6-UPS+2", "hexa8"])
def test_elimination_bit_for_bit(name, rng):
    """The kernel's elimination = the GFNI kernels' (all 2n columns) = the reference's on arrays, with
    weights, singular / undefined rows and known reason bits; every E(S) +inf -> bit 2, LFNI +inf."""
    from redkin.kernels import lfni as K

    model = redkin.load_model(name)
    set_backend("numpy")
    st = kinematics.kinematic_state_T(model, poses(model, rng, 300).T.copy())
    J_b, J_t = singular_rows(st["J_b"]), np.ascontiguousarray(st["J_t"])
    subsets = indices.counterpart_subsets(model.m, model.n)
    theta = np.linspace(0.5, 2.0, model.m)
    known = np.zeros(J_b.shape[2], np.int8)
    known[5] = 1
    E, E_dir, lfni, argmin, code = kernel(J_b, J_t, theta, subsets, known)
    E0, D0 = K.counterpart_errors_T(*readonly(J_b, J_t, *kernel_tables(theta, subsets), SINGULAR_RTOL))
    E1, D1 = general_indices.counterpart_errors_gj_T(J_b, J_t, theta, subsets)
    assert equal(E, E0.T) and equal(E_dir, np.moveaxis(D0, -1, 0)) and equal(E, E1.T) and equal(E_dir, np.moveaxis(D1, -1, 0))
    ref = indices.indices_from_T(subsets, E1, D1, (J_b.shape[2],), known | np.where(np.isinf(E1).all(axis=0), 2, 0))
    assert equal(lfni, ref.lfni) and equal(argmin, ref.argmin) and equal(code, ref.reason_code)
    assert code[4] == 2 and code[5] & 1 and np.isinf(lfni[4]) and argmin[4] == -1
    assert np.isinf(E[2][[model.m - 1 in S for S in subsets]]).all()  # the NaN leg


@pytest.mark.parametrize("n", [4, 5])
def test_elimination_any_n(n, rng):
    """n other than 6 (the elimination on the scratch array, no shipped model): the three eliminations agree."""
    from redkin.kernels import lfni as K

    J_b, J_t = singular_rows(rng.normal(size=(n + 2, n, 100))), rng.normal(size=(3, n, 100))
    subsets = indices.counterpart_subsets(n + 2, n)
    theta = np.linspace(0.5, 2.0, n + 2)
    E, E_dir = kernel(J_b, J_t, theta, subsets)[:2]
    E0, D0 = K.counterpart_errors_T(*readonly(J_b, J_t, *kernel_tables(theta, subsets), SINGULAR_RTOL))
    E1, D1 = general_indices.counterpart_errors_gj_T(J_b, J_t, theta, subsets)
    assert equal(E, E0.T) and equal(E_dir, np.moveaxis(D0, -1, 0)) and equal(E, E1.T) and equal(E_dir, np.moveaxis(D1, -1, 0))
    assert np.isinf(E[4]).all() and np.isfinite(E[50:]).all()


def test_written_out_elimination_is_current():
    """kernels/gauss_jordan6.py is what tools/make_gauss_jordan6.py writes."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parent.parent / "tools" / "make_gauss_jordan6.py"
    spec = importlib.util.spec_from_file_location("make_gauss_jordan6", path)
    tool = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tool)
    assert tool.TARGET.read_text() == tool.source()


def test_elimination_against_lapack(rng):
    """Independent: E(S) = ||J_t J_be^-1 Theta||_F with LAPACK's inverse, 1e-10 relative, at regular poses."""
    model = redkin.load_model("6-UPS+1")
    set_backend("numpy")
    st = kinematics.kinematic_state_T(model, rng.uniform(model.workspace.lower, model.workspace.upper, (200, 6)).T.copy())
    subsets = indices.counterpart_subsets(model.m, model.n)
    theta = np.linspace(0.5, 2.0, model.m)
    E = kernel(st["J_b"], st["J_t"], theta, subsets)[0]
    for u, S in enumerate(subsets):
        M = np.moveaxis(st["J_b"][list(S)], -1, 0)  # (N, 6, 6)
        G = np.moveaxis(st["J_t"], -1, 0) @ np.linalg.inv(M) * theta[list(S)]
        np.testing.assert_allclose(E[:, u], np.sqrt(np.sum(G * G, axis=(1, 2))), rtol=1e-10)


def test_distance_legs_bit_for_bit(rng):
    """The distance legs' q, w, J_b rows = legs_T, inverse_jacobian_T, with a leg of length 0 and a NaN pose."""
    from redkin.kernels.lfni_general import distance_legs_T

    model = redkin.load_model("6-UPS+1")
    set_backend("numpy")
    pT = poses(model, rng, 200).T.copy()
    r, R, _, _, _ = model.parameterisation.solve_T(pT)
    J_r, J_w = rng.normal(size=(2, 3, 6, pT.shape[1]))  # dense: every order of the sum shows (6-UPS's [I 0] would not)
    a = kinematics.platform_points_in_base_T(R, model.platform_points)
    B = model.base_points.copy()
    B[2] = r[:, 0] + a[2, :, 0]  # leg 3 of length 0 at pose 0
    r[:, 1] = np.nan
    q0, w0 = kinematics.legs_T(r, a, B)
    J0 = kinematics.inverse_jacobian_T(w0, a, J_r, J_w)
    q1, w1, J1 = distance_legs_T(*readonly(r, a, B, J_r, J_w))  # the driver's signature (r may come F-ordered)
    assert q0[2, 0] == 0.0 and np.isnan(w1[2, :, 0]).all() and np.isnan(q1[:, 1]).all()
    assert equal(q0, q1) and equal(w0, w1) and equal(J0, J1)


def test_platform_without_constraining_legs(rng):
    """A 6-DOF derived motion with no constraining leg is its description: x = p, the frames of p,
    converged (NaN input: non-finite), J_r = [I 0] and J_w the description's."""
    model = redkin.load_model("6-UPS+1")
    motion = model.parameterisation.motion
    p = rng.uniform(model.workspace.lower, model.workspace.upper, (50, 6))
    p[3] = np.nan
    sol = motion.solve(p)
    r, R, J_r6, J_w6 = motion.description.frames(p)
    ok = np.isfinite(p).all(axis=1)
    assert np.array_equal(sol.status == 0, ok) and sol.status[3] != 0 and (sol.iterations == 0).all()
    assert np.array_equal(sol.r[ok], r[ok]) and np.array_equal(sol.R[ok], R[ok])
    assert np.array_equal(sol.J_r[ok], J_r6[ok]) and np.array_equal(sol.J_w[ok], J_w6[ok])


def test_the_call_boundary_compiles_a_kernel_once_for_every_layout(rng):
    """kernels.backend.readonly (the drivers' call boundary): writable, F-ordered and strided inputs become
    read-only C arrays of the same values (a copy only where strided), a broadcast one stays a view (no
    copy of a zero stride), the caller's array keeps its flags; a kernel called through it with each
    form compiles one signature (numba types layout and writability apart)."""
    from redkin.kernels.lfni_general import distance_legs_T

    base = rng.normal(size=(3, 6, 40))
    forms = {"C": base.copy(), "F": np.asfortranarray(base), "strided": rng.normal(size=(3, 6, 80))[..., ::2],
             "broadcast": np.broadcast_to(base[..., :1], base.shape)}
    for name, a in forms.items():
        (v,) = readonly(a)
        assert not v.flags.writeable and equal(v, a), name
        assert v.flags.c_contiguous == (name != "broadcast") and np.shares_memory(v, a) == (name in ("C", "broadcast")), name
    assert forms["C"].flags.writeable and forms["F"].flags.writeable
    N = 40
    r, a, B = rng.normal(size=(3, N)), rng.normal(size=(6, 3, N)), rng.normal(size=(6, 3))
    J_r, J_w = rng.normal(size=(2, 3, 6, N))
    before = len(distance_legs_T.signatures)
    want = distance_legs_T(*readonly(r, a, B, J_r, J_w))
    once = len(distance_legs_T.signatures)
    strided = lambda x: np.repeat(x, 2, axis=-1)[..., ::2]  # noqa: E731  the same values, every other element
    for args in ((np.asfortranarray(r), a, B, J_r, J_w), (strided(r), strided(a), B.T.copy().T, np.asfortranarray(J_r), strided(J_w))):
        got = distance_legs_T(*readonly(*args))
        assert all(equal(x, y) for x, y in zip(want, got))
    assert once - before <= 1 and len(distance_legs_T.signatures) == once
