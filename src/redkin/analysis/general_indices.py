"""Local indices of the n >= 4 models (the 6-DOF machines): E(S), EX/EY/EZ, LFNI (paper Eqs. 24-26, Sec. 4.1).

J_be(S)^-1 by Gauss-Jordan elimination with partial pivoting in both backends: the NumPy reference
:func:`counterpart_errors_gj_T` on arrays of poses, the compiled :func:`local_indices_general` through
:mod:`redkin.kernels.lfni_general` per pose, the same operations in the same order (equal bit for bit,
tests/test_kernels_general.py; LAPACK's inverse, which the reference called before, differs in the last
bits). :mod:`redkin.analysis.indices` dispatches here.
"""

from __future__ import annotations

import numpy as np

from ..core.linalg import SINGULAR_RTOL
from ..kernels.backend import PARALLEL_MIN_POSES, hot_path, readonly, share_among_threads, threads
from ..kernels.crossing import swap_pivot_rows
from ..kernels.tables import kernel_tables
from .kinematics import closure_failed_T, kinematic_state_T, reachability_T, reason_code_T


#: Matrices (counterparts x poses) per block of :func:`counterpart_errors_gj_T`: bounds its temporaries
#: (the augmented matrices, n x 2n floats each: 2.4 MB for n = 6).
GJ_LANES = 4096


def counterpart_errors_gj_T(J_b, J_t, theta, subsets, rtol: float = SINGULAR_RTOL):
    """E (s, N) and EX, EY, EZ (s, 3, N) for n >= 4, J_be(S)^-1 by Gauss-Jordan elimination with partial
    pivoting: the compiled kernels' operations (:mod:`redkin.kernels.lfni`, :mod:`redkin.kernels.lfni_general`)
    entry by entry in their order, on arrays, so that both backends give the same bits (LAPACK's
    inverse differs in the last bits). +inf where J_be(S) is singular (a zero pivot, |det| <= rtol
    prod_i |row_i|) or not finite. J_b (m, n, N); J_t (3, n, N); theta (m,). In blocks of about
    :data:`GJ_LANES` matrices (each matrix's values are its own: the blocks change no bit)."""
    idx = np.asarray(subsets)  # (s, n)
    s, N = idx.shape[0], J_b.shape[2]
    E, E_dir = np.empty((s, N)), np.empty((s, 3, N))
    step = max(1, GJ_LANES // s)
    for lo in range(0, N, step):
        sl = slice(lo, lo + step)
        E[:, sl], E_dir[..., sl] = _gauss_jordan_errors(J_b[..., sl], J_t[..., sl], theta, idx, rtol)
    return E, E_dir


def _gauss_jordan_errors(J_b, J_t, theta, idx, rtol):
    """:func:`counterpart_errors_gj_T` of one block. Each step updates the columns right of the pivot
    column only: those left of it and the pivot's own are exact 0 and 1 off and on the pivot row (x - f * 0,
    x / pv of 0) and are never read again, so leaving them out changes no value the inverse holds (the
    written-out kernel, :mod:`redkin.kernels.gauss_jordan6`, leaves out these and more)."""
    n = J_b.shape[1]
    M = np.moveaxis(J_b[idx], 0, 2)  # (n, n, s, N): row i of subset u is leg idx[u, i]
    singular = ~np.isfinite(M).all(axis=(0, 1))
    M = np.where(singular, 0.0, M)
    hadamard = None
    for i in range(n):  # prod_i |row_i|, each sum of squares from 0.0, left to right
        ss = M[i, 0] * M[i, 0]
        for j in range(1, n):
            ss = ss + M[i, j] * M[i, j]
        hadamard = np.sqrt(ss) if hadamard is None else hadamard * np.sqrt(ss)
    W = np.zeros((n, 2 * n) + M.shape[2:])
    W[:, :n] = M
    for i in range(n):
        W[i, n + i] = 1.0
    det = np.ones(M.shape[2:])
    f = np.empty((2 * n,) + M.shape[2:])
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        for col in range(n):
            live = slice(col + 1, 2 * n)  # the columns the step changes
            piv = col + np.argmax(np.abs(W[col:, col]), axis=0)  # the first largest, as the kernels' strict >
            swap_pivot_rows(W, col, piv)
            pv = W[col, col].copy()
            singular |= ~(np.abs(pv) > 0.0)
            det = np.where(piv != col, -det, det) * pv
            np.divide(W[col, live], pv, out=W[col, live])
            for i in range(n):
                if i != col:
                    g = W[i, col]
                    update = f[live]
                    np.multiply(g, W[col, live], out=update)
                    np.subtract(W[i, live], update, out=W[i, live], where=g != 0.0)  # the kernels skip f = 0
        singular |= ~(np.abs(det) > rtol * hadamard)
        inv = W[:, n:]
        w = np.asarray(theta, float)[idx]  # (s, n)
        E2 = np.empty((3,) + M.shape[2:])
        for k in range(3):  # ||Lambda_k G(S)||^2, G = J_t J_be^-1 Theta_S (Eq. 25), sums from the left
            acc = None
            for c in range(n):
                g = J_t[k, 0] * inv[0, c]
                for b in range(1, n):
                    g = g + J_t[k, b] * inv[b, c]
                g = g * w[:, c, None]
                acc = g * g if acc is None else acc + g * g
            E2[k] = acc
        E = np.sqrt(E2[0] + E2[1] + E2[2])
        E_dir = np.sqrt(np.moveaxis(E2, 0, 1))
    E[singular] = np.inf
    E_dir[np.broadcast_to(singular[:, None], E_dir.shape)] = np.inf
    return E, E_dir


#: Poses per state block of :func:`local_indices_general`: the NumPy state's temporaries stay in cache
#: (6-UPS+1: 0.7 us of CPU per pose at 2048, 1.2 us at 8192, 2.0 us at 65536).
GENERAL_BLOCK = 4096


def local_indices_general(model, pT: np.ndarray, subsets, batch) -> tuple:
    """The fields E (batch + (s,)), E_dir (batch + (s, 3)), lfni, argmin, reason_code (batch) of
    :func:`~redkin.analysis.indices.local_indices` for n >= 4 at poses pT (n, N), by
    :func:`redkin.kernels.lfni_general.counterpart_indices_T`: per block of :data:`GENERAL_BLOCK` poses the
    state, then the counterparts (the reference's values bit for bit: its elimination,
    :func:`counterpart_errors_gj_T`). The blocks are shared among the kernels' threads, each running a
    block's NumPy state and its compiled counterparts (both release the GIL): the state, 45 % of the CPU
    of 6-UPS+1, was a serial part beside the parallel counterparts (2 threads gave 1.27x)."""
    from ..kernels.lfni_general import counterpart_indices_T

    s, N = len(subsets), pT.shape[1]
    E, E_dir = np.empty((N, s)), np.empty((N, s, 3))
    lfni, argmin, code = np.empty(N), np.empty(N, np.intp), np.empty(N, np.int8)
    theta, legs = kernel_tables(model.theta, subsets)

    def work(starts) -> None:
        for lo in starts:
            sl = slice(lo, lo + GENERAL_BLOCK)
            state = kinematic_state_T(model, pT[:, sl])
            known = reason_code_T(*reachability_T(model, state), None, closure_failed_T(state))
            counterpart_indices_T(*readonly(np.ascontiguousarray(state["J_b"], float), np.ascontiguousarray(state["J_t"], float),
                                            theta, legs, SINGULAR_RTOL, known), E[sl], E_dir[sl], lfni[sl], argmin[sl], code[sl])

    with hot_path(N):
        blocks = range(0, N, GENERAL_BLOCK)
        share_among_threads(work, blocks, min(threads(), len(blocks)) if N >= PARALLEL_MIN_POSES else 1)
    return E.reshape(batch + (s,)), E_dir.reshape(batch + (s, 3)), lfni.reshape(batch), argmin.reshape(batch), code.reshape(batch)
