"""Inverse kinematics, Jacobians and forward kinematics (paper Sec. 2.2, Eqs. 5-18).

Public functions take poses p (..., n) and return, per pose: q (..., m) leg
lengths [m]; w (..., m, 3) unit leg directions; J_b (..., m, n) the inverse
Jacobian (q' = J_b p', Eq. 15); J_t (..., 3, n) the TCP Jacobian (r_t' = J_t p',
Eq. 16). Vectors are in the base frame; velocities follow the order of p.

The ``*_T`` kernels compute the same in the pose-last layout of
:mod:`redkin.core` (N poses last); geometry may carry the pose axis too
(``B (m, 3, N)``), which lets a design study evaluate many designs in one call.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import checks
from .core.linalg import inverse_or_singular_T
from .core.rotations import cross
from .model import Manipulator

# ---------------------------------------------------------------- pose-last kernels


def _geometry_T(G: np.ndarray) -> np.ndarray:
    """(m, 3) -> (m, 3, 1); per-sample geometry (m, 3, N) passes through."""
    return G[..., None] if G.ndim == 2 else G


def platform_points_in_base_T(R: np.ndarray, A: np.ndarray) -> np.ndarray:
    """a_i = R A_i: R (3, 3, N), A (m, 3) or (m, 3, N) -> (m, 3, N) [m]."""
    if A.ndim == 2:
        return np.tensordot(A, R, axes=(1, 1))
    return np.einsum("ikn,jkn->ijn", A, R)


def legs_T(r, a, B) -> tuple[np.ndarray, np.ndarray]:
    """q_i and w_i from r + a_i = b_i + q_i w_i (Eqs. 7-9).

    r (3, N), a (m, 3, N), B (m, 3) or (m, 3, N) -> q (m, N) [m], w (m, 3, N).
    """
    d = r[None] + a - _geometry_T(B)
    q = np.sqrt(np.sum(d * d, axis=1))
    with np.errstate(divide="ignore", invalid="ignore"):
        w = d / q[:, None]
    return q, w


def inverse_jacobian_T(w, a, J_r, J_w, zeros=None) -> np.ndarray:
    """J_b rows w_i^T (J_r - [a_i x] J_w) (Eq. 14) = w_i^T J_r + (a_i x w_i)^T J_w.

    w, a (m, 3, N); J_r, J_w (3, n, N) -> J_b (m, n, N). ``zeros``: the
    parameterisation's structural zeros of (J_r, J_w), skipped.
    """
    c = cross(a, w, axis=1)
    m, n, N = w.shape[0], J_r.shape[1], J_r.shape[2]
    zr, zw = zeros if zeros is not None else (np.zeros((3, n), bool),) * 2
    J_b = np.zeros((m, n, N))
    for k in range(3):  # accumulate entry by entry: no (m, 3, n, N) temporary
        for j in range(n):
            if not zr[k, j]:
                J_b[:, j] += w[:, k] * J_r[k, j]
            if not zw[k, j]:
                J_b[:, j] += c[:, k] * J_w[k, j]
    return J_b


def tcp_jacobian_T(J_r, J_w, t) -> np.ndarray:
    """J_t = J_r - [t x] J_w (Eq. 16): J_r, J_w (3, n, N), t (3, N) -> (3, n, N).

    Column j: J_r e_j - t x (J_w e_j) = J_r e_j + (J_w e_j) x t.
    """
    return J_r + cross(J_w, t[:, None], axis=0)


@dataclass(frozen=True, eq=False)
class KinematicState:
    """Everything the indices need at a batch of poses (one evaluation, shared).

    p (..., n); r (..., 3) [m]; R (..., 3, 3); J_r, J_w (..., 3, n);
    a (..., m, 3) [m] platform joint centres R A_i in the base frame;
    q (..., m) [m]; w (..., m, 3); J_b (..., m, n); t (..., 3) [m] tool vector
    R tool; tcp (..., 3) [m]; J_t (..., 3, n).
    """

    p: np.ndarray
    r: np.ndarray
    R: np.ndarray
    J_r: np.ndarray
    J_w: np.ndarray
    a: np.ndarray
    q: np.ndarray
    w: np.ndarray
    J_b: np.ndarray
    t: np.ndarray
    tcp: np.ndarray
    J_t: np.ndarray


def kinematic_state_T(model: Manipulator, pT: np.ndarray, A=None, B=None) -> dict:
    """Pose-last state at pT (n, N): the fields of :class:`KinematicState` with N last.

    A, B override the model's platform / base points, (m, 3) or (m, 3, N).
    """
    A = model.platform_points if A is None else A
    B = model.base_points if B is None else B
    r, R, J_r, J_w = model.parameterisation.frames_T(pT)
    a = platform_points_in_base_T(R, A)
    q, w = legs_T(r, a, B)
    t = np.tensordot(model.tool, R, axes=(0, 1))  # R tool, (3, N)
    return dict(
        p=pT, r=r, R=R, J_r=J_r, J_w=J_w, a=a, q=q, w=w,
        J_b=inverse_jacobian_T(w, a, J_r, J_w, model.parameterisation.structural_zeros), t=t, tcp=r + t, J_t=tcp_jacobian_T(J_r, J_w, t),
    )


def _pose_first(x: np.ndarray, batch: tuple) -> np.ndarray:
    return np.moveaxis(x, -1, 0).reshape(batch + x.shape[:-1])


# ---------------------------------------------------------------- public API


def kinematic_state(model: Manipulator, p) -> KinematicState:
    """Inverse kinematics, J_b, TCP and J_t at poses p (..., n), in one pass."""
    p = checks.poses(p, model.parameterisation)
    batch = p.shape[:-1]
    state = kinematic_state_T(model, p.reshape(-1, model.n).T)
    return KinematicState(**{k: _pose_first(v, batch) for k, v in state.items()})


def inverse_kinematics(model: Manipulator, p) -> tuple[np.ndarray, np.ndarray]:
    """Leg lengths q (..., m) [m] and unit directions w (..., m, 3) at poses p (..., n), Eqs. (7)-(9)."""
    p = checks.poses(p, model.parameterisation)
    batch = p.shape[:-1]
    r, R, _, _ = model.parameterisation.frames_T(p.reshape(-1, model.n).T)
    q, w = legs_T(r, platform_points_in_base_T(R, model.platform_points), model.base_points)
    return _pose_first(q, batch), _pose_first(w, batch)


def inverse_jacobian(model: Manipulator, p) -> np.ndarray:
    """J_b (..., m, n) with q' = J_b p' (Eqs. 14-15, 18)."""
    return kinematic_state(model, p).J_b


def tcp_position(model: Manipulator, p) -> np.ndarray:
    """TCP r_t = r + R tool (..., 3) [m] in the base frame."""
    p = checks.poses(p, model.parameterisation)
    r, R, _, _ = model.parameterisation.frames(p)
    return r + R @ model.tool


def tcp_jacobian(model: Manipulator, p) -> np.ndarray:
    """J_t (..., 3, n) with r_t' = J_t p' (Eq. 16)."""
    return kinematic_state(model, p).J_t


# ---------------------------------------------------------------- forward kinematics

FK_STATUS = ("converged", "max_iterations", "singular", "non_finite")
CONVERGED, MAX_ITERATIONS, SINGULAR, NON_FINITE = range(4)


@dataclass(frozen=True, eq=False)
class FKSolution:
    """Per-pose result of :func:`forward_kinematics`.

    p : (..., n) solution (the last iterate where not converged).
    success : (...,) bool. iterations : (...,) int. residual : (...,) [m],
    max_i |q_i(p) - q_i| over the legs used. status : (...,) int code into
    :data:`FK_STATUS` (see :attr:`reason`). legs : the 0-based legs used.
    """

    p: np.ndarray
    success: np.ndarray
    iterations: np.ndarray
    residual: np.ndarray
    status: np.ndarray
    legs: tuple[int, ...]

    @property
    def reason(self):
        """Status names, shaped like the batch (a str for a single pose)."""
        return np.asarray(FK_STATUS, dtype=object)[self.status]

    @property
    def failures(self) -> int:
        """Number of poses that did not converge."""
        return int(np.size(self.success) - np.count_nonzero(self.success))


def forward_kinematics(
    model: Manipulator,
    q,
    legs=None,
    start=None,
    tol: float = 1e-12,
    max_iter: int = 30,
) -> FKSolution:
    """Platform pose from leg lengths by batched Newton on the analytic Jacobian.

    Parameters
    ----------
    q : (..., k) [m] lengths of the legs ``legs`` (all m legs when ``legs`` is None).
    legs : k distinct 0-based leg indices. k = n: the non-redundant counterpart made of
        these legs (square Newton, Eq. 20). k > n: least squares over these legs
        (Gauss-Newton on the normal equations). k < n is underdetermined: error.
    start : (..., n) or (n,) start pose (default the model's nominal pose); Newton finds
        the assembly mode nearest to it.
    tol : [m] convergence: max_i |q_i(p) - q_i| <= tol (square) or, for least squares,
        max |step| <= tol in pose units.
    max_iter : iteration cap per pose.

    Every pose is solved in the same vectorised loop; a pose that converges leaves the
    active set. Non-convergence is reported per pose, never raised.
    """
    legs = tuple(range(model.m)) if legs is None else checks.legs_subset(legs, model.m)
    n, k = model.n, len(legs)
    if k < n:
        raise ValueError(f"legs: {k} legs cannot fix an {n}-DOF pose (need at least {n})")
    q = checks.finite_array(q, "q", k, f"(..., {k}) [m], the lengths of legs {[i + 1 for i in legs]}")
    batch = q.shape[:-1]
    start = model.nominal_pose() if start is None else start
    start = checks.poses(start, model.parameterisation, "start")
    target = q.reshape(-1, k).T  # (k, N)
    N = target.shape[1]
    p = np.array(np.broadcast_to(start, batch + (n,)).reshape(-1, n).T, dtype=float)  # (n, N)
    status, iterations, residual = _newton_T(model, target, legs, p, tol, max_iter)
    return FKSolution(
        p=p.T.reshape(batch + (n,)),
        success=(status == CONVERGED).reshape(batch),
        iterations=iterations.reshape(batch),
        residual=residual.reshape(batch),
        status=status.reshape(batch),
        legs=legs,
    )


def _newton_T(model, target, legs, p, tol, max_iter):
    """Batched Newton / Gauss-Newton in place on p (n, N); returns status, iterations, residual."""
    n, k, N = model.n, len(legs), target.shape[1]
    A, B = model.platform_points[list(legs)], model.base_points[list(legs)]
    frames = model.parameterisation.frames_T
    square = k == n
    status = np.full(N, MAX_ITERATIONS, dtype=np.int8)
    iterations = np.zeros(N, dtype=np.int32)
    residual = np.full(N, np.inf)
    active = np.arange(N)
    for it in range(max_iter + 1 if N else 0):
        pa = p[:, active]
        r, R, J_r, J_w = frames(pa)
        a = platform_points_in_base_T(R, A)
        qa, w = legs_T(r, a, B)
        res = qa - target[:, active]  # (k, Na)
        res_max = np.max(np.abs(res), axis=0)
        residual[active] = res_max
        iterations[active] = it
        finite = np.isfinite(res_max)
        status[active[~finite]] = NON_FINITE
        keep = finite
        if square:
            done = finite & (res_max <= tol)
            status[active[done]] = CONVERGED
            keep = finite & ~done
        if it == max_iter or not keep.any():
            break
        if not keep.all():
            active, res, w, a, J_r, J_w = active[keep], res[:, keep], w[..., keep], a[..., keep], J_r[..., keep], J_w[..., keep]
        J = inverse_jacobian_T(w, a, J_r, J_w, model.parameterisation.structural_zeros)  # (k, n, Na)
        if square:
            J_inv, singular = inverse_or_singular_T(J)
            step = -np.sum(J_inv * res[None], axis=1)
        else:
            JtJ = np.einsum("kin,kjn->ijn", J, J)
            N_inv, singular = inverse_or_singular_T(JtJ)
            step = -np.sum(N_inv * np.einsum("kin,kn->in", J, res)[None], axis=1)
        status[active[singular]] = SINGULAR
        if singular.any():
            active, step = active[~singular], step[:, ~singular]
        p[:, active] += step
        if not square:  # least squares: converged when the Gauss-Newton step is negligible
            small = np.max(np.abs(step), axis=0) <= tol
            status[active[small]] = CONVERGED
            iterations[active[small]] = it + 1
            active = active[~small]
            if active.size == 0:
                break
    if not square and N:  # report the residual at the final iterate
        r, R, _, _ = frames(p)
        qa, _ = legs_T(r, platform_points_in_base_T(R, A), B)
        residual = np.max(np.abs(qa - target), axis=0)
    return status, iterations, residual
