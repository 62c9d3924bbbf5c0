"""The first run of a 6-DOF model (issue 23): its small grids take the NumPy reference throughout.

A `redkin gfni` or `workspace` of an n = 6 model compiled its kernels for 10-16 s at the first run after
an install. Every step of such a request now has a reference equal to the kernels bit for bit: the
kinematic state and E(S) (tests/test_kernels_general.py), the value-only LFNI (below), the crossing
check's determinant signs by the kernel's elimination on arrays (below, at the singular threshold
itself, where LAPACK's determinant rounds apart), the window maxima (exact). So a grid under
``backend.SMALL_REQUEST_POSES`` runs the reference while numba is not loaded
(``backend.reference_while_small``), and prints what the kernels print (fresh processes, below).
"""

import json
import math

import numpy as np
import pytest

from bitwise import bit_equal as equal
from test_startup import run

import redkin
from redkin.analysis import indices, kinematics
from redkin.core.linalg import SINGULAR_RTOL
from redkin.kernels import set_backend
from redkin.kernels.backend import readonly
from redkin.kernels.crossing import elimination_signs

pytest.importorskip("numba")


@pytest.fixture(autouse=True)
def _restore_backend():
    yield
    set_backend(None)


def scalar_elimination(M):
    """(det, prod_i ||row_i||) of one matrix M (n, n) in plain Python floats: elimination with partial
    pivoting (the first strictly largest |pivot|), det = +- prod of the pivots, stopping at a pivot 0."""
    W = [list(map(float, row)) for row in M]
    n = len(W)
    scale = 1.0
    for i, row in enumerate(W):
        ss = 0.0
        for x in row:
            ss += x * x
        scale = scale * math.sqrt(ss) if i else math.sqrt(ss)
    det = 1.0
    for k in range(n):
        piv = k
        for i in range(k + 1, n):
            if abs(W[i][k]) > abs(W[piv][k]):
                piv = i
        if piv != k:
            W[k], W[piv] = W[piv], W[k]
            det = -det
        det *= W[k][k]
        if W[k][k] == 0.0:
            break
        for i in range(k + 1, n):
            f = W[i][k] / W[k][k]
            for j in range(k, n):
                W[i][j] -= f * W[k][j]
    return det, scale


def kernel_signs(M, rtol):
    """crossing_compiled.counterpart_signs_T of the matrices M (n, n, N): one counterpart, the rows in order."""
    from redkin.kernels.crossing_compiled import counterpart_signs_T

    n = M.shape[0]
    return counterpart_signs_T(*readonly(np.ascontiguousarray(M), np.arange(n, dtype=np.int64)[None], rtol))[0]


@pytest.mark.parametrize("n", [4, 6])
def test_determinant_signs_at_the_threshold_are_the_kernels(n, rng, monkeypatch):
    """At rtol = |det| / scale of the matrix itself (the elimination's det, in plain Python), whether |det| >
    rtol * scale rests on the last bit: crossing.jacobian_signs_T's reference answers as its kernel, matrix by
    matrix; LAPACK's determinant, the reference before, answers otherwise for some of them."""
    from redkin.analysis import crossing
    from redkin.core.linalg import determinant_or_singular_T

    M = rng.normal(size=(n, n, 40))
    M[-1] = M[0] + M[1] + 1e-9 * M[-1]  # near-singular: det within a few orders of the threshold
    M[1, 0, ::2] = -M[0, 0, ::2]  # every other matrix: a tie for the first pivot (the first row wins)
    lapack_apart = 0
    for p in range(M.shape[2]):
        det, scale = scalar_elimination(M[:, :, p])
        rtol = abs(det) / scale
        for r in (rtol, np.nextafter(rtol, 0.0), np.nextafter(rtol, 1.0)):
            monkeypatch.setattr(crossing, "SINGULAR_RTOL", r)
            got = []
            for name in ("numpy", "numba"):
                set_backend(name)
                got.append(crossing.jacobian_signs_T(M[:, :, p:p + 1], [tuple(range(n))])[0])
            assert equal(got[0], got[1]) and equal(elimination_signs(M[:, :, p:p + 1], r), got[1]), (p, r)
            lapack = np.sign(np.nan_to_num(determinant_or_singular_T(M[:, :, p:p + 1], r)[0])).astype(np.int8)
            lapack_apart += int(lapack[0] != got[1][0])
        assert kernel_signs(M[:, :, p:p + 1], rtol / 2)[0] == np.sign(det)  # well above it: the sign of det
    assert lapack_apart > 0


def test_elimination_signs_of_singular_and_undefined_matrices(rng, monkeypatch):
    """Batches of 6 x 6 and 5 x 5 matrices with exact zeros, repeated and zero rows, NaN and inf entries,
    integer entries (exact cancellations): the kernel's signs bit for bit (in blocks of 37 matrices, the
    last one short); away from the threshold LAPACK's."""
    from redkin.kernels import crossing

    monkeypatch.setattr(crossing, "SIGN_LANES", 37)
    for n in (5, 6):
        M = rng.normal(size=(n, n, 500))
        M[:, 0, 0:20] = 0.0
        M[1, :, 20:40] = M[0, :, 20:40]
        M[2, :, 40:50] = 0.0
        M[3, 2, 50:55] = np.nan
        M[1, 1, 55:60] = np.inf
        M[:, :, 60:160] = np.round(3 * M[:, :, 60:160])
        want = kernel_signs(M, SINGULAR_RTOL)
        assert equal(elimination_signs(M, SINGULAR_RTOL), want)
        assert (want[:60] == 0).all() and (want[200:] != 0).all()
        det = np.linalg.det(np.moveaxis(M[:, :, 200:], -1, 0))
        assert (want[200:] == np.sign(det)).all()


def test_value_only_lfni_of_6_dof_models_is_the_references(rng):
    """kernels.lfni.lfni_value_T (the GFNI's value-only LFNI) against the reference's min_S E(S) for n = 6,
    singular and undefined rows included."""
    from redkin.kernels import lfni as K
    from redkin.kernels.tables import kernel_tables

    for name in ("6-UPS+1", "hexa8"):
        model = redkin.load_model(name)
        ws = model.workspace
        span = np.asarray(ws.upper) - np.asarray(ws.lower)
        P = rng.uniform(np.asarray(ws.lower) - 0.5 * span, np.asarray(ws.upper) + 0.5 * span, (400, 6))
        set_backend("numpy")
        st = kinematics.kinematic_state_T(model, P.T.copy())
        J_b, J_t = st["J_b"].copy(), np.ascontiguousarray(st["J_t"])
        J_b[1, :, 0], J_b[-1, :, 1], J_b[:, :, 2] = J_b[0, :, 0], np.nan, J_b[0, :, 2]
        subsets = indices.counterpart_subsets(model.m, 6)
        theta = np.linspace(0.5, 2.0, model.m)
        want = indices.lfni_value_T(J_b, J_t, theta, subsets)
        got = K.lfni_value_T(*readonly(J_b, J_t, *kernel_tables(theta, subsets), SINGULAR_RTOL))
        assert equal(got, want) and np.isinf(want[2]) and np.isfinite(want).sum() > 200


def command(argv):
    """(numba loaded?, stdout) of ``redkin argv`` run in a fresh interpreter."""
    code = ("import contextlib, io, json, sys\nfrom redkin.cli import main\nout = io.StringIO()\n"
            f"with contextlib.redirect_stdout(out):\n    assert main({argv!r}) == 0\n"
            "print(json.dumps({'numba': 'numba' in sys.modules, 'text': out.getvalue()}))")
    out = run(code)
    return out["numba"], out["text"]


@pytest.mark.parametrize("argv", [["gfni", "6-UPS+1", "--json"], ["workspace", "6-UPS+1", "--json"]])
def test_a_first_grid_command_of_a_6_dof_model_imports_no_numba_and_prints_what_the_kernels_print(argv):
    """Its 15625 poses: the reference throughout, no numba imported, in a fresh process; the same JSON as
    this process's, where numba is loaded (the kernels: gfni's value-only LFNI and signs, workspace's full
    output), byte for byte."""
    import contextlib
    import io
    import sys

    from redkin.cli import main

    loaded, text = command(argv)
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(argv) == 0
    assert not loaded and "numba" in sys.modules
    assert text == out.getvalue() and json.loads(text)["gfni"] > 0


def test_the_request_counts_once_and_a_large_one_takes_the_kernels():
    """Small calls of an n = 6 model's value-only LFNI and signs take the reference (compiled_for, as n <= 3);
    reference_while_small: below SMALL_REQUEST_POSES compiled() and compiled_for() are False inside (any
    call size), the request counted once against the budget; at SMALL_REQUEST_POSES nothing is forced."""
    out = run("import json, sys\nimport numpy as np\nimport redkin\nfrom redkin.analysis import crossing, workspace\n"
              "from redkin.kernels import backend\nM = redkin.load_model('6-UPS+1')\n"
              "pT = np.tile(M.nominal_pose()[:, None], (1, 50))\n"
              "signs = np.empty((7, 50), np.int8)\nL = workspace.lfni_values_T(M, pT, signs=signs)\n"
              "assert np.isfinite(L).all() and (signs != 0).all()\nsmall = 'numba' in sys.modules\n"
              "backend._state['small'] = 0\n"
              "with backend.reference_while_small(backend.SMALL_REQUEST_POSES - 1):\n"
              "    inside = [backend.compiled(), backend.compiled_for(10**9), backend.compiled_for(1)]\n"
              "spent = backend._state['small']\n"
              "with backend.reference_while_small(backend.SMALL_REQUEST_POSES):\n    large = backend.compiled()\n"
              "print(json.dumps({'inside': inside, 'spent': spent, 'want': backend.SMALL_REQUEST_POSES - 1,"
              " 'large': large, 'numba': 'numba' in sys.modules, 'small': small}))")
    assert not out["small"]
    assert out["inside"] == [False, False, False] and out["spent"] == out["want"]
    assert out["large"] and out["numba"]


def test_the_first_compile_of_a_process_is_announced_once(monkeypatch):
    """announce_compiles: one line before numba's first compile (a cache miss), none for a call that finds its
    kernel compiled, none once the stream is withdrawn."""
    import io

    from numba import njit

    from redkin.kernels import backend

    monkeypatch.setitem(backend._notice, "shown", False)
    buf = io.StringIO()
    backend.announce_compiles(buf)
    try:
        f, g = njit(lambda x: x + 1.0), njit(lambda x: x * 2.0)  # new functions, no cache: each compiles
        f(1.0)
        assert buf.getvalue() == backend.COMPILE_NOTICE + "\n"
        f(2.0), g(1.0)
        assert buf.getvalue() == backend.COMPILE_NOTICE + "\n"
        monkeypatch.setitem(backend._notice, "shown", False)
        f(3.0)  # compiled already: no event
        assert buf.getvalue() == backend.COMPILE_NOTICE + "\n"
    finally:
        backend.announce_compiles(None)
    njit(lambda x: x - 1.0)(1.0)
    assert buf.getvalue() == backend.COMPILE_NOTICE + "\n"
