"""Local performance indices (paper Sec. 2.3 and 4.1), batched over poses.

For every non-redundant counterpart, i.e. every n-subset S of the m legs whose
rows J_be(S) of J_b are independent, the TCP error gain is

    G(S) = J_t J_be(S)^-1 Theta_S                     (..., 3, n)    Eq. (25)
    E(S) = ||G(S)||_F                                               Eq. (26) / (34)
    EX(S), EY(S), EZ(S) = ||Lambda_{x,y,z} G(S)||_F  (row norms)    Sec. 4.1
    LFNI = min_S E(S)                                               Eq. (24) / (26)

A singular counterpart has E(S) = +inf. With m - n = 1, subset S leaves out
exactly one leg h, the force-controlled chain of E(h) (Eq. 34).

Beyond the paper (issue #11, end of this module): the orientation error E_R(S) =
||J_w J_be(S)^-1 Theta||_F, the combined index sqrt(E^2 + (L E_R)^2) with a stated length L,
the all-position estimate ||J_t J_b^+ Theta||_F beside LFNI, the unit-consistent classical
indices, and the directions a machine can err in (a planar machine has no EZ).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from itertools import combinations

import numpy as np

from .. import validate
from ..core.linalg import SINGULAR_RTOL, frobenius, inverse_or_singular_T
from ..core.rotations import cross
from ..errors import InputError, require_memory
from ..kernels.backend import apply_threads, compiled, compiled_for, readonly
from ..kernels.tables import kernel_tables, pair_tables
from .fused import cached_chain_plan, chain_indices, distance_indices
from .fused_planar import cached_planar_plan, planar_indices
from .general_indices import counterpart_errors_gj_T, local_indices_general
from .kinematics import (
    REACH_SINGULAR, closure_failed_T, kinematic_state, kinematic_state_T, reachability_T, reason_code_T, reason_text, require_model,
)
from ..model import Manipulator

#: Chunk of poses processed at once: keeps the (chunk, subsets, n, n) temporaries in cache.
CHUNK = 8192


def counterpart_bytes(n: int) -> int:
    """Memory [bytes] per counterpart of an n-DOF model at one pose: its leg tuple and the gains, inverse
    and errors of the local indices, about 4 n^2 + 16 n + 16 floats (a 24-leg 6-DOF model, 134596
    counterparts: 194 MB above the interpreter for `redkin lfni`, 1.4 kB each; the estimate 2 kB)."""
    return 8 * (4 * n * n + 16 * n + 16)


def counterpart_subsets(m: int, n: int) -> tuple[tuple[int, ...], ...]:
    """All n-subsets of the legs 0..m-1, lexicographic (C(m, n) of them); integers 1 <= n <= m.
    ResourceLimitError before the enumeration when C(m, n) counterparts need more memory than allowed
    (:func:`redkin.errors.memory_limit`; e.g. 40 legs and 6 DOF: 3838380 of them)."""
    m = validate.count(m, "m", 1)
    n = validate.count(n, "n", 1, m)
    count = math.comb(m, n)
    if count > 1000:  # the shipped models have at most 70: no check on the hot path
        require_memory(float(count) * counterpart_bytes(n), f"the {count} counterparts (every {n} of the {m} legs)",
                       hint="a model with fewer legs", plural=True)
    return _counterpart_subsets(m, n)


@lru_cache(maxsize=None)
def _counterpart_subsets(m: int, n: int) -> tuple[tuple[int, ...], ...]:
    return tuple(combinations(range(m), n))


def force_legs(subsets, m: int) -> tuple[tuple[int, ...], ...]:
    """The legs left out of each subset (the force-controlled chains)."""
    return tuple(tuple(sorted(set(range(m)) - set(s))) for s in subsets)


def force_label(force, per_leg: bool = True) -> str:
    """Label of the actuators in force control, 1-based: "chain 2,5" where each leg has one (the paper's
    word), else "act. 2,5" (in-branch actuation counts actuators); "no chain" where none is (m = n)."""
    return (("chain " if per_leg else "act. ") + ",".join(str(i + 1) for i in force)) if len(force) else "no chain"


def tcp_error_gains_T(J_b, J_t, theta, subsets) -> tuple[np.ndarray, np.ndarray]:
    """G(S) = J_t J_be(S)^-1 Theta_S for every subset (Eq. 25), pose-last.

    J_b (m, n, N); J_t (3, n, N); theta (m,); subsets: s tuples of n legs.
    Returns G (s, 3, n, N) (NaN where singular) and singular (s, N) bool.
    """
    idx = np.asarray(subsets)  # (s, n)
    J_be = np.moveaxis(J_b[idx], 0, 2)  # (n, n, s, N): matrix axes first
    J_be_inv, singular = inverse_or_singular_T(J_be)  # (n, n, s, N), (s, N)
    # G[a, c, s] = sum_b J_t[a, b] J_be^-1[b, c, s] theta[S_c], accumulated over b
    G = J_t[:, 0, None, None] * J_be_inv[0]  # (3, n, s, N)
    for b in range(1, J_t.shape[1]):
        G += J_t[:, b, None, None] * J_be_inv[b]
    G = G * np.asarray(theta, float)[idx].T[None, :, :, None]
    return np.moveaxis(G, 2, 0), singular


def tcp_error_gains(J_b, J_t, theta, subsets) -> tuple[np.ndarray, np.ndarray]:
    """Pose-first :func:`tcp_error_gains_T`: J_b (..., m, n), J_t (..., 3, n) ->
    G (..., s, 3, n), singular (..., s)."""
    J_b, J_t = np.asarray(J_b, float), np.asarray(J_t, float)
    batch = J_b.shape[:-2]
    m, n = J_b.shape[-2:]
    G, singular = tcp_error_gains_T(
        np.moveaxis(J_b.reshape(-1, m, n), 0, -1), np.moveaxis(J_t.reshape(-1, 3, n), 0, -1), theta, subsets
    )
    s = len(subsets)
    return np.moveaxis(G, -1, 0).reshape(batch + (s, 3, n)), np.moveaxis(singular, -1, 0).reshape(batch + (s,))


@dataclass(frozen=True, eq=False)
class LocalIndices:
    """Local indices at a batch of poses.

    subsets : s tuples of 0-based legs (position-controlled counterpart legs; every leg, actuator and
        counterpart in the Python API is 0-based, the command line and reports count from 1).
    E : (..., s) E(S) = ||J_t J_be^-1 Theta||_F, +inf where singular (computed also where
        the pose is unreachable: the value the geometry gives, not a usable index).
    E_dir : (..., s, 3) EX, EY, EZ of each subset.
    lfni : (...,) min_S E(S) where the pose is reachable, +inf where it is not (stroke,
        passive-joint limit, every counterpart singular), as in the workspace map.
    argmin : (...,) int index into ``subsets`` of the best counterpart (-1 where unreachable).
    reason_code : (...,) int8 bits :data:`~redkin.analysis.kinematics.REACH_STROKE` |
        ``REACH_SINGULAR`` | ``REACH_JOINT_LIMIT``; 0 where reachable.
    leg_count : the model's m (subsets given by the caller may leave out its last legs).
    """

    subsets: tuple[tuple[int, ...], ...]
    E: np.ndarray
    E_dir: np.ndarray
    lfni: np.ndarray
    argmin: np.ndarray
    reason_code: np.ndarray
    leg_count: int | None = None

    @property
    def reachable(self) -> np.ndarray:
        """(...,) bool: no stroke or passive-joint limit violated and some counterpart regular."""
        return np.asarray(self.reason_code) == 0

    @property
    def reason(self):
        """(...,) str: "" where reachable, else e.g. "stroke limit violated" (a str for one pose)."""
        text = reason_text(self.reason_code)
        return text if isinstance(text, np.ndarray) else str(text)

    @property
    def m(self) -> int:
        """Number of legs of the model (``leg_count``; else the highest leg the subsets name)."""
        return self.leg_count if self.leg_count is not None else 1 + max(max(s) for s in self.subsets)

    def argmin_legs(self):
        """The best counterpart's position-controlled legs per pose, 0-based (as ``subsets``), nested
        like the batch: a list of n leg indices, or None where there is none (``argmin`` -1: the pose
        is unreachable or every counterpart singular). One pose gives one list (or None); the legs
        index ``q`` and go straight into ``forward_kinematics(..., legs=...)``."""
        table = [list(s) for s in self.subsets]
        arg = np.asarray(self.argmin)
        if arg.ndim == 0:
            return table[int(arg)] if arg >= 0 else None
        return np.frompyfunc(lambda k: table[k] if k >= 0 else None, 1, 1)(arg).tolist()


def counterpart_errors_T(state: dict, theta, subsets) -> tuple[np.ndarray, np.ndarray]:
    """E(S) (s, N) and EX, EY, EZ (s, 3, N) of every subset, pose-last; +inf where singular.

    EX, EY, EZ are the row norms ||Lambda_k G(S)||_F of the gains of Eq. (25) (Sec. 4.1)
    and E(S)^2 = EX^2 + EY^2 + EZ^2. n = 3: the cross-product form of the inverse
    (:func:`_counterpart_errors_n3_T`); n >= 4: :func:`~redkin.analysis.general_indices.counterpart_errors_gj_T`.
    """
    n, N = state["J_b"].shape[1:]  # kernels.lfni: bit for bit (tested), so a small batch may take the reference
    if compiled_for(N):
        return _compiled_errors_T(state["J_b"], state["J_t"], theta, subsets)
    if n >= 3:  # the adjugate's pair cross products (n = 3), Gauss-Jordan as the kernels (n >= 4)
        return (_counterpart_errors_n3_T if n == 3 else counterpart_errors_gj_T)(state["J_b"], state["J_t"], theta, subsets)
    G, singular = tcp_error_gains_T(state["J_b"], state["J_t"], theta, subsets)  # n <= 2: the adjugate
    return _finish(np.sum(G * G, axis=2), np.where(singular, 0.0, 1.0))


def _compiled_errors_T(J_b, J_t, theta, subsets):
    """E (s, N), E_dir (s, 3, N) by :mod:`redkin.kernels.lfni` (n = 3: the adjugate kernel)."""
    from ..kernels import lfni as K

    J_b, J_t = np.ascontiguousarray(J_b, float), np.ascontiguousarray(J_t, float)
    tables = kernel_tables(theta, subsets)
    apply_threads(J_b.shape[2])
    kernel = K.counterpart_errors_n3_T if J_b.shape[1] == 3 else K.counterpart_errors_T
    return kernel(*readonly(J_b, J_t, *tables, SINGULAR_RTOL))


def lfni_value_T(J_b, J_t, theta, subsets, lean: bool = False) -> np.ndarray:
    """min_S E(S) (N,) from J_b (m, n, N), J_t (3, n, N), pose-last: the value only (no E_dir, no
    argmin), +inf where every counterpart is singular; reachability is the caller's. The compiled
    kernels repeat the reference's operations (bit for bit); ``lean`` (n = 3) takes the
    lean form instead (min of E^2, one square root: 1e-14 relative, tested)."""
    if compiled():
        from ..kernels import lfni as K

        J_b, J_t = np.ascontiguousarray(J_b, float), np.ascontiguousarray(J_t, float)
        tables = kernel_tables(theta, subsets)
        apply_threads(J_b.shape[2])
        if J_b.shape[1] == 3:
            return K.lfni_value_n3_T(*readonly(J_b, J_t, *tables, SINGULAR_RTOL, not lean))
        return K.lfni_value_T(*readonly(J_b, J_t, *tables, SINGULAR_RTOL))
    E, E_dir = counterpart_errors_T({"J_b": J_b, "J_t": J_t}, theta, subsets)
    regular = np.isfinite(E) & np.isfinite(E_dir).all(axis=1)
    return np.min(np.where(regular, E, np.inf), axis=0)


def _finish(E2: np.ndarray, scale: np.ndarray):
    """E, E_dir from squared row norms E2 (s, 3, N) over scale^2 (s, N); scale 0 -> +inf."""
    singular = scale == 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / np.abs(scale)
        E = np.sqrt(E2[:, 0] + E2[:, 1] + E2[:, 2]) * inv
        E_dir = np.sqrt(E2, out=E2) * inv[:, None]
    if singular.any():  # rare: set +inf explicitly (E2 may be NaN there)
        E[singular] = np.inf
        E_dir[np.broadcast_to(singular[:, None], E_dir.shape)] = np.inf
    return E, E_dir


def _counterpart_errors_n3_T(J_b, J_t, theta, subsets, rtol: float = SINGULAR_RTOL):
    """E and EX, EY, EZ for n = 3 from the adjugate: J_be^-1 = [r_j x r_k, r_k x r_i, r_i x r_j] / det.

    Each leg pair's cross product serves every subset holding that pair (for m = 4: 6 cross
    products instead of 12), and ||Lambda_a J_t J_be^-1 Theta||^2 =
    sum_c theta_c^2 (J_t col_c)_a^2 / det^2. J_b (m, 3, N), J_t (3, 3, N).
    """
    pairs, columns, legs = pair_tables(tuple(subsets))
    N = J_b.shape[2]
    X = np.empty((len(pairs), 3, N))
    Y = np.empty((len(pairs), 3, N))
    for c, (i, j) in enumerate(pairs):  # views, no gathered copies of J_b
        X[c] = cross(J_b[i], J_b[j], axis=0)
        np.multiply(J_t[:, 0], X[c, 0], out=Y[c])  # Y = J_t X
        Y[c] += J_t[:, 1] * X[c, 1]
        Y[c] += J_t[:, 2] * X[c, 2]
    Y *= Y
    w2 = np.asarray(theta, float)[legs] ** 2  # (s, 3): weight of each adjugate column
    unweighted = bool(np.all(w2 == 1.0))  # Theta = I, the usual case: skip the products
    E2 = np.empty((len(legs), 3, N))
    det = np.empty((len(legs), N))
    for s_, cols in enumerate(columns):
        if unweighted:
            np.add(Y[cols[0]], Y[cols[1]], out=E2[s_])
            E2[s_] += Y[cols[2]]
        else:
            np.multiply(Y[cols[0]], w2[s_, 0], out=E2[s_])
            E2[s_] += w2[s_, 1] * Y[cols[1]]
            E2[s_] += w2[s_, 2] * Y[cols[2]]
        r, x = J_b[legs[s_, 0]], X[cols[0]]  # r_i . (r_j x r_k) in the kernel's order (einsum sums one pose otherwise)
        det[s_] = r[0] * x[0] + r[1] * x[1] + r[2] * x[2]
    norms = np.sqrt(np.sum(J_b * J_b, axis=1))  # (m, N)
    hadamard = norms[legs[:, 0]] * norms[legs[:, 1]] * norms[legs[:, 2]]
    singular = ~(np.abs(det) > rtol * hadamard)  # also catches NaN
    return _finish(E2, np.where(singular, 0.0, det))


def local_indices(model: Manipulator, p, subsets=None) -> LocalIndices:
    """E(S), EX/EY/EZ(S), LFNI, its arg-min subset and reachability at poses p (..., n).

    ``subsets`` defaults to every n-subset of the m legs (else: a list of n distinct
    0-based legs each). Where a pose is unreachable (stroke or passive-joint limit
    violated, every counterpart singular) LFNI is +inf and ``reason`` says why; E(S) is
    still computed. Poses are processed in chunks of :data:`CHUNK` so that temporaries
    stay in cache.
    """
    p = validate.poses(p, require_model(model).parameterisation)
    subsets = counterpart_subsets(model.m, model.n) if subsets is None else checked_subsets(subsets, model.m, model.n)
    batch, pT = p.shape[:-1], p.reshape(-1, model.n).T
    if model.is_explicit_distance and model.n == 3 and compiled_for(pT.shape[1]):  # one fused kernel (bit for bit, tested)
        return LocalIndices(subsets, *distance_indices(model, pT, subsets, batch), leg_count=model.m)
    if model.n == 3 and pT.shape[1] > 1 and compiled_for(pT.shape[1]) and cached_chain_plan(model) is not None:  # the same
        # for closed-form chain legs (a single pose not: the reference rounds it apart from a batch, measured)
        return LocalIndices(subsets, *chain_indices(model, pT, subsets, batch, reference_indices_T), leg_count=model.m)
    if model.n == 2 and pT.shape[1] > 1 and compiled_for(pT.shape[1]) and cached_planar_plan(model) is not None:  # x-y machines
        return LocalIndices(subsets, *planar_indices(model, pT, subsets, batch), leg_count=model.m)  # (bit for bit, tested)
    if model.n >= 4 and compiled_for(pT.shape[1]):  # the counterparts in one parallel pass (bit for bit, tested)
        return LocalIndices(subsets, *local_indices_general(model, pT, subsets, batch), leg_count=model.m)
    return reference_indices_T(model, pT, subsets, batch)


def reference_indices_T(model: Manipulator, pT: np.ndarray, subsets, batch: tuple | None = None) -> LocalIndices:
    """:func:`local_indices` at poses pT (n, N) by the reference path, CHUNK poses at a time: the kinematic
    state, the counterparts' errors, the reason codes; leading shape ``batch`` (default (N,)). Also where a
    fused kernel leaves a pose to the reference (``fused.chain_indices``)."""
    N, s = pT.shape[1], len(subsets)
    E, E_dir, code = np.empty((s, N)), np.empty((s, 3, N)), np.empty(N, np.int8)
    for lo in range(0, N, CHUNK):
        sl = slice(lo, lo + CHUNK)
        state = kinematic_state_T(model, pT[:, sl])
        E[:, sl], E_dir[..., sl] = counterpart_errors_T(state, model.theta, subsets)
        code[sl] = reason_code_T(*reachability_T(model, state), np.isinf(E[:, sl]).all(axis=0), closure_failed_T(state))
    return indices_from_T(subsets, E, E_dir, (N,) if batch is None else batch, code, model.m)


def checked_subsets(subsets, m: int, n: int, field: str = "subsets") -> tuple[tuple[int, ...], ...]:
    """A non-empty list of counterparts, each n distinct 0-based legs (InputError otherwise)."""
    if isinstance(subsets, (str, bytes)) or not np.iterable(subsets):
        raise InputError(f"{field}: expected a list of counterparts, each {n} 0-based leg indices, got {subsets!r}")
    out = tuple(validate.legs_subset(S, m, f"{field}[{j}]") for j, S in enumerate(subsets))
    if not out:
        raise InputError(f"{field}: expected at least one counterpart of {n} legs, got none")
    for j, S in enumerate(out):
        if len(S) != n:
            raise InputError(f"{field}[{j}]: a counterpart has exactly {n} legs, got {len(S)}")
    return out


def indices_from_T(subsets, E: np.ndarray, E_dir: np.ndarray, batch: tuple, reason_code=None, m=None) -> LocalIndices:
    """LocalIndices, pose-first with leading shape ``batch``, from pose-last E (s, N), E_dir (s, 3, N).

    ``reason_code`` (N,): the bits of :func:`~redkin.analysis.kinematics.reason_code_T`; by default only
    "every counterpart singular", from E. LFNI and argmin are +inf / -1 wherever the code is not 0.
    """
    s = len(subsets)
    lfni, argmin = min_and_argmin(E, axis=0)
    if reason_code is None:
        code = np.where(~np.isfinite(lfni), REACH_SINGULAR, 0).astype(np.int8)
    else:
        code = np.asarray(reason_code, np.int8)
    unreachable = code != 0
    if unreachable.any():
        lfni = np.where(unreachable, np.inf, lfni)
        argmin = np.where(unreachable, -1, argmin)
    return LocalIndices(
        subsets=subsets,
        E=E.T.reshape(batch + (s,)),
        E_dir=np.moveaxis(E_dir, -1, 0).reshape(batch + (s, 3)),
        lfni=lfni.reshape(batch),
        argmin=argmin.reshape(batch),
        reason_code=code.reshape(batch),
        leg_count=m,
    )


def min_and_argmin(E: np.ndarray, axis: int = -1) -> tuple[np.ndarray, np.ndarray]:
    """Minimum over ``axis`` and its (first) index, -1 where every entry is +inf (NaN counts as +inf)."""
    E = np.moveaxis(E, axis, 0)
    best, argmin = np.where(np.isnan(E[0]), np.inf, E[0]), np.zeros(E.shape[1:], dtype=np.intp)
    for k in range(1, E.shape[0]):  # a few subsets: running minimum on contiguous rows
        better = E[k] < best
        best[better] = E[k][better]
        argmin[better] = k
    return best, np.where(np.isfinite(best), argmin, -1)


#: Relative tolerance within which counterparts attain a minimum together (a tie).
TIE_RTOL = 1e-12


def attains_minimum(V: np.ndarray) -> np.ndarray:
    """(..., s) bool: entries within TIE_RTOL of the minimum over the last axis (finite only)."""
    best = np.min(V, axis=-1, keepdims=True)
    return (V <= best * (1 + TIE_RTOL)) & np.isfinite(V)


def first_minimiser(V: np.ndarray, order) -> np.ndarray:
    """Index (...,) of the minimiser over the last axis, ties broken by ``order`` (a permutation of
    the subsets, e.g. by force chain), so exact symmetric ties never flicker with rounding noise."""
    order = np.asarray(order)
    ranked = attains_minimum(V)[..., order]
    pick = order[np.argmax(ranked, axis=-1)]
    return np.where(ranked.any(axis=-1), pick, -1)


def lfni(model: Manipulator, p) -> np.ndarray:
    """LFNI (...,) at poses p (..., n), Eq. (26); +inf where the pose is unreachable
    (see :attr:`LocalIndices.reason`)."""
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
    defined : (...,) bool, False where J_b is not finite (a leg of length 0 has no
        direction); there condition and all_position are +inf, manipulability and
        sigma_min NaN. Reachability (stroke, joint limits) is :func:`local_indices`' concern.
    """

    condition: np.ndarray
    manipulability: np.ndarray
    sigma_min: np.ndarray
    all_position: np.ndarray
    defined: np.ndarray


def classical_indices(model: Manipulator, p) -> ClassicalIndices:
    """Condition number, manipulability, sigma_min of J_b and the all-legs estimate at p (..., n).

    A pose whose J_b is not finite is flagged (``defined`` False), never raised for the batch.
    """
    state = kinematic_state(model, p)
    defined = np.isfinite(state.J_b).all(axis=(-2, -1)) & np.isfinite(state.J_t).all(axis=(-2, -1))
    J_b = np.where(defined[..., None, None], state.J_b, 0.0)  # SVD / pinv only of finite matrices
    J_t = np.where(defined[..., None, None], state.J_t, 0.0)
    sv = np.linalg.svd(J_b, compute_uv=False)
    smax, smin = sv[..., 0], sv[..., -1]
    rank_deficient = ~(smin > 1e-12 * smax)
    with np.errstate(divide="ignore", invalid="ignore"):
        condition = np.where(rank_deficient, np.inf, smax / np.where(rank_deficient, 1.0, smin))
    pinv = np.linalg.pinv(J_b)  # (..., n, m)
    all_pos = frobenius(np.matmul(J_t, pinv) * model.theta)
    all_pos = np.where(rank_deficient, np.inf, all_pos)
    nan = np.nan
    return ClassicalIndices(
        condition=np.where(defined, condition, np.inf),
        manipulability=np.where(defined, np.prod(sv, axis=-1), nan),
        sigma_min=np.where(defined, smin, nan),
        all_position=np.where(defined, all_pos, np.inf),
        defined=defined,
    )


# ---------------------------------------------------------------- issue #11: indices that answer what users ask
#
#   E_R(S) = ||J_w J_be(S)^-1 Theta_S||_F        [rad per unit actuator error]   (orientation error)
#   E_L(S) = ||[J_t; L J_w] J_be(S)^-1 Theta_S||_F = sqrt(E(S)^2 + (L E_R(S))^2)   (combined, length L)
#   E_all  = ||J_t J_b^+ Theta||_F,  E_R,all = ||J_w J_b^+ Theta||_F                (all m in position control)
#
# E_L is the Frobenius norm of the gain from actuator errors to the platform twist with its angular part
# scaled by L: the error of a point at distance L from the TCP is dr_t + dtheta x d, so L turns the rotation
# error into the displacement it causes at the rim of the platform. It is the unweighted sum of squares the
# paper's E(S) is, extended by three rows; L is stated with every value (:func:`characteristic_length`).

#: Default characteristic length when the model offers none [m] (stated wherever it is used).
DEFAULT_LENGTH = 1.0
#: A Jacobian row counts as identically zero when |row| <= ZERO_ROW_RTOL * max |J| at every sample.
ZERO_ROW_RTOL = 1e-12
#: Poses sampled (seeded) in the workspace box to find the rows a model cannot err in.
DIRECTION_SAMPLES = 32
AXIS_NAMES = ("x", "y", "z")


def characteristic_length(model) -> tuple[float, str]:
    """(L [m], where it comes from): the platform radius max_i |A_i| (platform joint points in the
    platform frame) of the distance legs, else half the diagonal of the workspace box's translational span,
    else :data:`DEFAULT_LENGTH`. Used to homogenise rotation and translation (combined index, J_b columns).
    The source says when chain legs are left out of the radius (their A_i are not distance-leg points)."""
    A = np.asarray(getattr(model, "platform_points", np.empty((0, 3))), float).reshape(-1, 3)
    finite = np.isfinite(A).all(axis=1)  # a chain leg's A_i is NaN: not a distance-leg point
    radius = float(np.max(np.linalg.norm(A[finite], axis=1))) if finite.any() else 0.0
    if radius > 0:
        return radius, "platform radius max |A_i|" + ("" if finite.all() else " of the distance legs")
    par, ws = model.parameterisation, getattr(model, "workspace", None)
    metres = [k for k, u in enumerate(par.units) if u == "m"]
    if ws is not None and metres:
        span = np.asarray(ws.upper, float)[metres] - np.asarray(ws.lower, float)[metres]
        if np.linalg.norm(span) > 0:
            return float(0.5 * np.linalg.norm(span)), "half the diagonal of the workspace box (translations)"
    return DEFAULT_LENGTH, f"default {DEFAULT_LENGTH:g} m (the model has no platform radius)"


def checked_length(length, model=None) -> tuple[float, str]:
    """(L, source) from a user's ``length`` (a positive finite number [m]), or the model's default."""
    if length is None:
        return characteristic_length(model)
    try:
        ok = not isinstance(length, (bool, np.bool_)) and bool(np.isfinite(length) and length > 0)
    except TypeError:
        ok = False
    if not ok:
        raise InputError(f"length: expected a characteristic length > 0 [m], got {length!r}")
    return float(length), "given"


@dataclass(frozen=True)
class ErrorDirections:
    """The base-frame directions a model's platform can err in (Sec. 4.1's EX, EY, EZ and their
    rotational counterparts).

    translational : (3,) bool, J_t row x / y / z is not identically zero over the workspace.
    rotational : (3,) bool, J_w row about x / y / z is not identically zero.
    how : "structural zeros" (from the parameterisation) or "sampled" (at seeded poses of the box).
    """

    translational: tuple[bool, bool, bool]
    rotational: tuple[bool, bool, bool]
    how: str

    @property
    def omitted(self) -> tuple[str, ...]:
        """Names of the translational directions the machine cannot err in, e.g. ("z",) for a planar machine."""
        return tuple(a for a, t in zip(AXIS_NAMES, self.translational) if not t)

    def note(self) -> str:
        """One line for people ("" when every direction applies)."""
        if not self.omitted:
            return ""
        names = ", ".join("E" + a.upper() for a in self.omitted)
        return (f"{names}: omitted, the platform cannot move along {', '.join(self.omitted)} "
                f"(J_t row identically zero, {self.how})")


def _structural_directions(par) -> ErrorDirections | None:
    """Directions from the parameterisation's structural zeros of (J_r, J_w), or None without them.

    J_t = J_r - [t x] J_w (Eq. 16): entry (a, j) is zero for every tool t iff J_r[a, j] = 0 and
    J_w[b, j] = 0 for both b != a.
    """
    zeros = getattr(par, "structural_zeros", None)
    if zeros is None:
        return None
    Zr, Zw = (np.asarray(z, bool) for z in zeros)
    t_zero = [bool(Zr[a].all() and all(Zw[b].all() for b in range(3) if b != a)) for a in range(3)]
    return ErrorDirections(tuple(not z for z in t_zero), tuple(not bool(Zw[a].all()) for a in range(3)), "structural zeros")


def _sample_poses(model, count: int, seed: int) -> np.ndarray:
    """(count, n) seeded poses in the workspace box (else within +-0.05 of the nominal pose)."""
    rng = np.random.default_rng(seed)
    ws = getattr(model, "workspace", None)
    if ws is not None:
        return rng.uniform(ws.lower, ws.upper, size=(count, model.n))
    return model.nominal_pose() + rng.uniform(-0.05, 0.05, size=(count, model.n))


def error_directions(model, samples: int = DIRECTION_SAMPLES, seed: int = 0) -> ErrorDirections:
    """Which of x, y, z (translation of the TCP) and about x, y, z (rotation) the platform can err in.

    From the structural zeros of the parameterisation where it states them; otherwise from J_t and
    J_w at ``samples`` seeded poses of the workspace box: a row is identically zero when it is below
    ZERO_ROW_RTOL x max |J| at every finite sample (never from one pose, where a row may vanish by
    coincidence, e.g. the z-rotation row sin(beta) gamma' of z-beta-gamma at beta = 0).
    """
    found = _structural_directions(model.parameterisation)
    if found is not None:
        return found
    try:
        poses = _sample_poses(model, samples, seed)
    except InputError:  # no workspace and no named pose: nothing to judge by, every direction counts
        return ErrorDirections((True, True, True), (True, True, True), "unknown (no pose to sample)")
    state = kinematic_state_T(model, poses.T)
    out = []
    for J in (state["J_t"], state["J_w"]):  # (3, n, N)
        finite = np.isfinite(J).all(axis=(0, 1))
        if not finite.any():  # nothing to judge by: every direction counts
            out.append((True, True, True))
            continue
        J = J[..., finite]
        scale = max(float(np.max(np.abs(state["J_t"][..., finite]))), float(np.max(np.abs(J))), 1e-300)
        out.append(tuple(bool(np.max(np.abs(J[a])) > ZERO_ROW_RTOL * scale) for a in range(3)))
    return ErrorDirections(out[0], out[1], "sampled")


@dataclass(frozen=True, eq=False)
class OrientationIndices:
    """Orientation and combined indices per counterpart at a batch of poses.

    subsets : s tuples of 0-based position-controlled legs.
    E : (..., s) E(S) of Eq. (26) [m per unit actuator error]; E_R : (..., s) E_R(S) =
        ||J_w J_be(S)^-1 Theta||_F [rad per unit actuator error]; E_R_dir : (..., s, 3) its row
        norms (rotation about base x, y, z); combined : (..., s) sqrt(E^2 + (L E_R)^2).
        +inf where the counterpart is singular.
    length : L [m]; length_source : where L comes from.
    min_E_R, min_combined : (...,) minima over the counterparts, +inf where the pose is unreachable;
    argmin_E_R, argmin_combined : (...,) indices into ``subsets`` (-1 where unreachable).
    reason_code : (...,) int8 reachability bits as in :class:`LocalIndices`.
    """

    subsets: tuple[tuple[int, ...], ...]
    E: np.ndarray
    E_R: np.ndarray
    E_R_dir: np.ndarray
    combined: np.ndarray
    length: float
    length_source: str
    min_E_R: np.ndarray
    argmin_E_R: np.ndarray
    min_combined: np.ndarray
    argmin_combined: np.ndarray
    reason_code: np.ndarray

    @property
    def reachable(self) -> np.ndarray:
        return np.asarray(self.reason_code) == 0


def orientation_errors_T(state: dict, theta, subsets) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """E (s, N), E_R (s, N) and E_R_dir (s, 3, N), pose-last; +inf where the counterpart is singular.

    G_R(S) = J_w J_be(S)^-1 Theta_S is :func:`tcp_error_gains_T` with J_w in place of J_t.
    """
    G, singular = tcp_error_gains_T(state["J_b"], state["J_t"], theta, subsets)
    G_R, _ = tcp_error_gains_T(state["J_b"], state["J_w"], theta, subsets)
    scale = np.where(singular, 0.0, 1.0)
    E, _ = _finish(np.sum(G * G, axis=2), scale)
    E_R, E_R_dir = _finish(np.sum(G_R * G_R, axis=2), scale)
    bad = ~np.isfinite(E) | ~np.isfinite(E_R)  # a NaN gain (degenerate leg) counts as singular
    return np.where(bad, np.inf, E), np.where(bad, np.inf, E_R), np.where(bad[:, None], np.inf, E_R_dir)


def orientation_indices(model: Manipulator, p, length=None, subsets=None) -> OrientationIndices:
    """E_R(S), the combined index sqrt(E^2 + (L E_R)^2) and their minima over the counterparts at p (..., n).

    length : L [m] (default :func:`characteristic_length`, the platform radius). Unreachable poses
    (stroke, passive-joint limit, every counterpart singular) have +inf minima, as LFNI does.
    """
    p = validate.poses(p, require_model(model).parameterisation)
    L, source = checked_length(length, model)
    subsets = counterpart_subsets(model.m, model.n) if subsets is None else checked_subsets(subsets, model.m, model.n)
    batch, pT = p.shape[:-1], p.reshape(-1, model.n).T
    N, s = pT.shape[1], len(subsets)
    E, E_R, E_R_dir, code = np.empty((s, N)), np.empty((s, N)), np.empty((s, 3, N)), np.empty(N, np.int8)
    for lo in range(0, N, CHUNK):
        sl = slice(lo, lo + CHUNK)
        state = kinematic_state_T(model, pT[:, sl])
        E[:, sl], E_R[:, sl], E_R_dir[..., sl] = orientation_errors_T(state, model.theta, subsets)
        code[sl] = reason_code_T(*reachability_T(model, state), np.isinf(E[:, sl]).all(axis=0))
    combined = np.sqrt(E * E + (L * E_R) ** 2)
    unreachable = code != 0
    minima = []
    for V in (E_R, combined):
        best, arg = min_and_argmin(V, axis=0)
        minima += [np.where(unreachable, np.inf, best).reshape(batch), np.where(unreachable, -1, arg).reshape(batch)]
    pose_first = lambda X: np.moveaxis(X, -1, 0).reshape(batch + X.shape[:-1])  # noqa: E731
    return OrientationIndices(subsets, pose_first(E), pose_first(E_R), pose_first(E_R_dir), pose_first(combined),
                              L, source, *minima, code.reshape(batch))


@dataclass(frozen=True, eq=False)
class AllPositionIndices:
    """What redundancy buys at a batch of poses: every actuator in position control, the actuator
    errors reconciled in the least-squares sense (the pose minimising sum_i (q_i(p) - q_i)^2).

    all_position : (...,) ||J_t J_b^+ Theta||_F [m per unit actuator error], the TCP error gain;
    all_position_R : (...,) ||J_w J_b^+ Theta||_F [rad per unit actuator error];
    lfni : (...,) LFNI (Eq. 26), the best hybrid counterpart;
    gain : (...,) lfni / all_position (> 1: all-position control beats the best counterpart);
    all +inf (gain NaN) where the pose is unreachable or J_b rank-deficient.
    redundant : m > n (with m = n there is one counterpart, J_b^+ = J_b^-1 and nothing to choose).
    """

    all_position: np.ndarray
    all_position_R: np.ndarray
    lfni: np.ndarray
    gain: np.ndarray
    reason_code: np.ndarray
    redundant: bool

    @property
    def reachable(self) -> np.ndarray:
        return np.asarray(self.reason_code) == 0


def all_position_gains(J_b, J_t, J_w, theta) -> tuple[np.ndarray, np.ndarray]:
    """(||J_t J_b^+ Theta||_F, ||J_w J_b^+ Theta||_F) for pose-first J_b (..., m, n), J_t, J_w (..., 3, n).

    J_b^+ = (J_b^T J_b)^-1 J_b^T (full column rank); +inf where J_b is rank-deficient or not finite.
    """
    J_b = np.asarray(J_b, float)
    finite = np.isfinite(J_b).all(axis=(-2, -1)) & np.isfinite(J_t).all(axis=(-2, -1)) & np.isfinite(J_w).all(axis=(-2, -1))
    M = np.where(finite[..., None, None], J_b, 0.0)
    sv = np.linalg.svd(M, compute_uv=False)
    deficient = ~(sv[..., -1] > 1e-12 * sv[..., 0]) | ~finite
    pinv = np.linalg.pinv(M) * np.asarray(theta, float)  # (..., n, m): J_b^+ Theta
    out = []
    for J in (J_t, J_w):
        J = np.where(finite[..., None, None], J, 0.0)
        out.append(np.where(deficient, np.inf, frobenius(J @ pinv)))
    return out[0], out[1]


def all_position_indices(model: Manipulator, p) -> AllPositionIndices:
    """The all-position-controlled estimates beside LFNI at poses p (..., n); see :class:`AllPositionIndices`."""
    p = validate.poses(p, require_model(model).parameterisation)
    batch, flat = p.shape[:-1], p.reshape(-1, model.n)
    li = local_indices(model, flat)
    t, r = np.empty(flat.shape[0]), np.empty(flat.shape[0])
    for lo in range(0, flat.shape[0], CHUNK):
        st = kinematic_state(model, flat[lo:lo + CHUNK])
        t[lo:lo + CHUNK], r[lo:lo + CHUNK] = all_position_gains(st.J_b, st.J_t, st.J_w, model.theta)
    code = np.asarray(li.reason_code)
    bad = (code != 0) | ~np.isfinite(t)
    t, r = np.where(bad, np.inf, t), np.where(bad, np.inf, r)
    with np.errstate(invalid="ignore", divide="ignore"):
        gain = np.where(bad, np.nan, li.lfni / np.where(bad, 1.0, t))
    return AllPositionIndices(t.reshape(batch), r.reshape(batch), li.lfni.reshape(batch), gain.reshape(batch),
                              code.reshape(batch), model.m > model.n)


def nothing_to_choose(model) -> str:
    """The one line a study prints for m = n ("" when the model is redundant)."""
    if model.m > model.n:
        return ""
    return (f"{model.name}: m = n = {model.n}, no actuation redundancy: one counterpart, all actuators in "
            "position control; there is nothing to choose (the all-position estimate equals LFNI)")


def workspace_statistics(values, reachable) -> dict:
    """{"mean", "min", "max", "samples"} of ``values`` over the reachable samples with a finite value
    (NaN statistics and 0 samples where there are none): nothing unreachable is averaged."""
    v = np.asarray(values, float)[np.asarray(reachable, bool)]
    v = v[np.isfinite(v)]
    if not v.size:
        return {"mean": float("nan"), "min": float("nan"), "max": float("nan"), "samples": 0}
    return {"mean": float(v.mean()), "min": float(v.min()), "max": float(v.max()), "samples": int(v.size)}


def redundancy_summary(model: Manipulator, p) -> dict:
    """LFNI, the all-position estimate and their ratio over poses p (N, n): per quantity the
    mean / min / max over the reachable samples (:func:`workspace_statistics`)."""
    ap = all_position_indices(model, p)
    ok = ap.reachable & np.isfinite(ap.all_position)
    return {
        "lfni": workspace_statistics(ap.lfni, ok),
        "all_position": workspace_statistics(ap.all_position, ok),
        "all_position_rotation": workspace_statistics(ap.all_position_R, ok),
        "gain": workspace_statistics(ap.gain, ok),
        "samples": int(np.size(ap.lfni)),
        "reachable": int(np.count_nonzero(ok)),
        "redundant": ap.redundant,
        "note": nothing_to_choose(model),
    }


@dataclass(frozen=True, eq=False)
class HomogenisedIndices:
    """cond / manipulability / sigma_min of the unit-consistent J_b (Sec. 1's classical indices).

    J_h = D_q J_b D_p^-1 with D_p = diag(1 for a coordinate in m, L for one in rad) and D_q = diag(1
    for an actuator in m, L for one in rad): angles become arc lengths at radius L, so every entry is
    dimensionless and the singular values compare like with like. condition +inf where rank-deficient;
    NaN / +inf where J_b is not finite (``defined`` False).
    """

    condition: np.ndarray
    manipulability: np.ndarray
    sigma_min: np.ndarray
    defined: np.ndarray
    length: float
    length_source: str
    mixed_units: bool


def homogenised_jacobian(J_b, coordinate_units, actuator_units, length: float) -> np.ndarray:
    """J_h (..., m, n) = D_q J_b D_p^-1 (see :class:`HomogenisedIndices`); ``length`` L [m]."""
    col = np.array([1.0 / length if u == "rad" else 1.0 for u in coordinate_units])
    row = np.array([length if u == "rad" else 1.0 for u in actuator_units])
    return np.asarray(J_b, float) * row[:, None] * col[None, :]


def homogenised_indices(model: Manipulator, p, length=None) -> HomogenisedIndices:
    """Unit-consistent condition number, manipulability and sigma_min of J_b at p (..., n)."""
    L, source = checked_length(length, model)
    units = tuple(model.parameterisation.units)
    actuators = tuple(getattr(model, "actuator_units", ("m",) * model.m))
    J = homogenised_jacobian(kinematic_state(model, p).J_b, units, actuators, L)
    defined = np.isfinite(J).all(axis=(-2, -1))
    sv = np.linalg.svd(np.where(defined[..., None, None], J, 0.0), compute_uv=False)
    smax, smin = sv[..., 0], sv[..., -1]
    deficient = ~(smin > 1e-12 * smax)
    with np.errstate(divide="ignore", invalid="ignore"):
        cond = np.where(deficient, np.inf, smax / np.where(deficient, 1.0, smin))
    return HomogenisedIndices(np.where(defined, cond, np.inf), np.where(defined, np.prod(sv, axis=-1), np.nan),
                              np.where(defined, smin, np.nan), defined, L, source, len(set(units + actuators)) > 1)
