"""Local performance indices (paper Sec. 2.3 and 4.1), batched over poses.

For every non-redundant counterpart, i.e. every n-subset S of the m legs whose
rows J_be(S) of J_b are independent, the TCP error gain is

    G(S) = J_t J_be(S)^-1 Theta_S                     (..., 3, n)    Eq. (25)
    E(S) = ||G(S)||_F                                               Eq. (26) / (34)
    EX(S), EY(S), EZ(S) = ||Lambda_{x,y,z} G(S)||_F  (row norms)    Sec. 4.1
    LFNI = min_S E(S)                                               Eq. (24) / (26)

A singular counterpart has E(S) = +inf. With m - n = 1, subset S leaves out
exactly one leg h, the force-controlled chain of E(h) (Eq. 34).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from itertools import combinations

import numpy as np

from . import checks
from .core.linalg import frobenius, inverse_or_singular
from .kinematics import KinematicState, kinematic_state
from .model import Manipulator

#: Chunk of poses processed at once: keeps the (chunk, subsets, n, n) temporaries in cache.
CHUNK = 8192


@lru_cache(maxsize=None)
def counterpart_subsets(m: int, n: int) -> tuple[tuple[int, ...], ...]:
    """All n-subsets of the legs 0..m-1, lexicographic (C(m, n) of them)."""
    return tuple(combinations(range(m), n))


def force_legs(subsets, m: int) -> tuple[tuple[int, ...], ...]:
    """The legs left out of each subset (the force-controlled chains)."""
    return tuple(tuple(sorted(set(range(m)) - set(s))) for s in subsets)


def tcp_error_gains(J_b, J_t, theta, subsets) -> tuple[np.ndarray, np.ndarray]:
    """G(S) = J_t J_be(S)^-1 Theta_S for every subset (Eq. 25).

    J_b : (..., m, n); J_t : (..., 3, n); theta : (m,); subsets : s tuples of n legs.
    Returns G (..., s, 3, n) (NaN where singular) and singular (..., s) bool.
    """
    idx = np.asarray(subsets)
    J_be = J_b[..., idx, :]  # (..., s, n, n)
    J_be_inv, singular = inverse_or_singular(J_be)
    G = np.matmul(J_t[..., None, :, :], J_be_inv) * np.asarray(theta)[idx][:, None, :]
    return G, singular


@dataclass(frozen=True, eq=False)
class LocalIndices:
    """Local indices at a batch of poses.

    subsets : s tuples of 0-based legs (position-controlled counterpart legs).
    E : (..., s) E(S) = ||J_t J_be^-1 Theta||_F, +inf where singular.
    E_dir : (..., s, 3) EX, EY, EZ of each subset.
    lfni : (...,) min_S E(S), +inf where every counterpart is singular.
    argmin : (...,) int index into ``subsets`` of the best counterpart (-1 where none).
    """

    subsets: tuple[tuple[int, ...], ...]
    E: np.ndarray
    E_dir: np.ndarray
    lfni: np.ndarray
    argmin: np.ndarray

    @property
    def m(self) -> int:
        return 1 + max(max(s) for s in self.subsets)

    def argmin_legs(self) -> list:
        """The best counterpart's legs, 1-based, per pose (nested like the batch)."""
        legs = np.array([[i + 1 for i in s] for s in self.subsets] + [[0] * len(self.subsets[0])])
        return legs[self.argmin].tolist()

    def direction_argmin(self) -> np.ndarray:
        """(..., 3) subset index minimising EX, EY, EZ (Sec. 4.1)."""
        return np.argmin(self.E_dir, axis=-2)


def _indices_from_state(state: KinematicState, theta, subsets):
    G, singular = tcp_error_gains(state.J_b, state.J_t, theta, subsets)
    E_dir = np.sqrt(np.einsum("...ij,...ij->...i", G, G))  # row norms: Lambda_k G
    E_dir[singular] = np.inf
    E = np.sqrt(np.sum(E_dir**2, axis=-1))
    return E, E_dir


def local_indices(model: Manipulator, p, subsets=None) -> LocalIndices:
    """E(S), EX/EY/EZ(S), LFNI and its arg-min subset at poses p (..., n).

    ``subsets`` defaults to every n-subset of the m legs. Poses are processed in
    chunks of :data:`CHUNK` so that temporaries stay small.
    """
    p = checks.poses(p, model.parameterisation)
    subsets = counterpart_subsets(model.m, model.n) if subsets is None else tuple(map(tuple, subsets))
    batch = p.shape[:-1]
    flat = p.reshape(-1, model.n)
    N, s = flat.shape[0], len(subsets)
    E = np.empty((N, s))
    E_dir = np.empty((N, s, 3))
    for lo in range(0, N, CHUNK):
        state = kinematic_state(model, flat[lo : lo + CHUNK], validate=False)
        E[lo : lo + CHUNK], E_dir[lo : lo + CHUNK] = _indices_from_state(state, model.theta, subsets)
    lfni, argmin = min_and_argmin(E)
    return LocalIndices(
        subsets=subsets,
        E=E.reshape(batch + (s,)),
        E_dir=E_dir.reshape(batch + (s, 3)),
        lfni=lfni.reshape(batch),
        argmin=argmin.reshape(batch),
    )


def min_and_argmin(E: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Minimum over the last axis and its index, -1 where every entry is +inf."""
    argmin = np.argmin(E, axis=-1)
    best = np.take_along_axis(E, argmin[..., None], axis=-1)[..., 0]
    return best, np.where(np.isfinite(best), argmin, -1)


def lfni(model: Manipulator, p) -> np.ndarray:
    """LFNI (...,) at poses p (..., n), Eq. (26)."""
    return local_indices(model, p).lfni


# ---------------------------------------------------------------- classical indices


@dataclass(frozen=True, eq=False)
class ClassicalIndices:
    """Indices the paper compares against (Sec. 1), from the singular values of J_b.

    condition : (...,) sigma_max / sigma_min of J_b (+inf where rank-deficient).
    manipulability : (...,) prod_i sigma_i = sqrt(det(J_b^T J_b)).
    sigma_min : (...,) smallest singular value.
    all_position : (...,) ||J_t J_b^+ Theta||_F, the TCP error estimate when every leg is in
        position control and the errors are reconciled in the least-squares sense.
    """

    condition: np.ndarray
    manipulability: np.ndarray
    sigma_min: np.ndarray
    all_position: np.ndarray


def classical_indices(model: Manipulator, p) -> ClassicalIndices:
    """Condition number, manipulability, sigma_min of J_b and the all-legs estimate at p (..., n)."""
    state = kinematic_state(model, p)
    sv = np.linalg.svd(state.J_b, compute_uv=False)
    smax, smin = sv[..., 0], sv[..., -1]
    rank_deficient = ~(smin > 1e-12 * smax)
    with np.errstate(divide="ignore"):
        condition = np.where(rank_deficient, np.inf, smax / np.where(rank_deficient, 1.0, smin))
    pinv = np.linalg.pinv(state.J_b)  # (..., n, m)
    all_pos = frobenius(np.matmul(state.J_t, pinv) * model.theta)
    all_pos = np.where(rank_deficient, np.inf, all_pos)
    return ClassicalIndices(condition, np.prod(sv, axis=-1), smin, all_pos)
