"""Batched small-matrix algebra with singularity reported as data."""

from __future__ import annotations

import numpy as np

from .rotations import cross

#: A square matrix counts as singular when |det A| <= SINGULAR_RTOL * prod_i ||row_i(A)||
#: (Hadamard's bound makes the ratio a scale-free "volume sine" in [0, 1]).
SINGULAR_RTOL = 1e-10


def inverse_or_singular(
    A: np.ndarray, rtol: float = SINGULAR_RTOL
) -> tuple[np.ndarray, np.ndarray]:
    """Inverse of each square matrix, with a singularity mask instead of an exception.

    Parameters
    ----------
    A : (..., n, n) array
    rtol : relative determinant threshold, see :data:`SINGULAR_RTOL`.

    Returns
    -------
    A_inv : (..., n, n) array; NaN where singular.
    singular : (...,) bool array.

    For n = 3 the inverse is the adjugate over the determinant, whose columns
    are cross products of the rows (A^-1 = [a2 x a3, a3 x a1, a1 x a2] / det):
    branch-free, vectorised and far faster than a batched LAPACK call.
    """
    A = np.asarray(A, dtype=float)
    n = A.shape[-1]
    hadamard = np.prod(np.sqrt(np.einsum("...ij,...ij->...i", A, A)), axis=-1)
    if n == 3:
        a0, a1, a2 = A[..., 0, :], A[..., 1, :], A[..., 2, :]
        c0, c1, c2 = cross(a1, a2), cross(a2, a0), cross(a0, a1)
        det = np.einsum("...i,...i->...", a0, c0)
        singular = ~(np.abs(det) > rtol * hadamard)  # also catches NaN
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = np.stack((c0, c1, c2), axis=-1) / np.where(singular, np.nan, det)[..., None, None]
        return inv, singular
    if n == 2:
        det = A[..., 0, 0] * A[..., 1, 1] - A[..., 0, 1] * A[..., 1, 0]
        singular = ~(np.abs(det) > rtol * hadamard)
        adj = np.stack(
            (np.stack((A[..., 1, 1], -A[..., 0, 1]), -1), np.stack((-A[..., 1, 0], A[..., 0, 0]), -1)),
            axis=-2,
        )
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = adj / np.where(singular, np.nan, det)[..., None, None]
        return inv, singular
    sign, logdet = np.linalg.slogdet(np.nan_to_num(A, nan=0.0, posinf=0.0, neginf=0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = sign * np.exp(logdet) / hadamard
    singular = ~(np.abs(ratio) > rtol) | ~np.isfinite(A).all(axis=(-2, -1))
    safe = np.where(singular[..., None, None], np.eye(n), A)
    inv = np.linalg.inv(safe)
    inv[singular] = np.nan
    return inv, singular


def solve_or_singular(
    A: np.ndarray, b: np.ndarray, rtol: float = SINGULAR_RTOL
) -> tuple[np.ndarray, np.ndarray]:
    """Solve ``A x = b`` for (..., n, n) A and (..., n) b; NaN and a mask where singular."""
    inv, singular = inverse_or_singular(A, rtol)
    return np.einsum("...ij,...j->...i", inv, b), singular


def frobenius(M: np.ndarray) -> np.ndarray:
    """Frobenius norm over the last two axes: (..., a, b) -> (...)."""
    return np.sqrt(np.einsum("...ij,...ij->...", M, M))


def null_space(A: np.ndarray, rtol: float = 1e-9) -> np.ndarray:
    """Orthonormal basis (k, d) of the null space of one matrix A (r, d), rows as vectors."""
    A = np.atleast_2d(np.asarray(A, dtype=float))
    d = A.shape[1]
    if A.shape[0] == 0:
        return np.eye(d)
    _, s, vt = np.linalg.svd(A)
    rank = int(np.sum(s > rtol * max(s[0], 1.0)))
    return vt[rank:]


def matrix_rank(A: np.ndarray, rtol: float = 1e-9) -> int:
    """Numerical rank of one matrix (relative tolerance on the singular values)."""
    A = np.atleast_2d(np.asarray(A, dtype=float))
    if A.size == 0:
        return 0
    s = np.linalg.svd(A, compute_uv=False)
    return int(np.sum(s > rtol * max(s[0], 1.0)))
