"""One batched damped Gauss-Newton (Levenberg-Marquardt) for every closure system, status per pose.

Constraints are data, solving is a function: leg inverse kinematics and the derived motion
both hand :func:`gauss_newton` a residual e(x) with its Jacobian de/dx; every pose of the
batch runs in the same vectorised loop, with its own damping, and leaves the loop when it
is decided. Nothing is raised for a bad pose: its status says what happened.

Status codes (the forward-kinematics vocabulary of :mod:`redkin.analysis.kinematics`, same order):
converged=0 (max |e| <= tol), max_iterations=1, singular=2 (stalled where de/dx is rank
deficient), non_finite=3, diverged=4 (an iterate left |x| <= x_max), unreachable=5 (a
least-squares stationary point whose residual stays above tol).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

STATUS = ("converged", "max_iterations", "singular", "non_finite", "diverged", "unreachable")
CONVERGED, MAX_ITERATIONS, SINGULAR, NON_FINITE, DIVERGED, UNREACHABLE = range(6)

#: de/dx counts as rank deficient when sigma_min / sigma_max < RANK_RTOL.
RANK_RTOL = 1e-10
_MU_START, _MU_MIN, _MU_MAX = 1e-8, 1e-16, 1e8
#: A pose is at a least-squares stationary point when |J^T e| <= STATIONARY_COS |J|_F |e|
#: (the residual is normal to the range of J); above tol it is unreachable (or singular).
STATIONARY_COS = 1e-7


@dataclass(frozen=True, eq=False)
class SolveResult:
    """x (N, K) the last accepted iterate; status (N,) int8 into :data:`STATUS`;
    iterations (N,) int; residual (N,) max |e(x)| at x."""

    x: np.ndarray
    status: np.ndarray
    iterations: np.ndarray
    residual: np.ndarray


def rank_deficient(J: np.ndarray) -> np.ndarray:
    """(...) bool: sigma_min(J) / sigma_max(J) < RANK_RTOL for J (..., M, K) (singular values, not J^T J), or M < K."""
    if J.shape[-2] < J.shape[-1]:
        return np.ones(J.shape[:-2], bool)
    s = np.linalg.svd(J, compute_uv=False)
    return ~(s[..., -1] > RANK_RTOL * s[..., 0])


def _transpose_times(J: np.ndarray, e: np.ndarray) -> np.ndarray:
    """J^T e (N, K) for J (N, M, K), e (N, M)."""
    return np.matmul(e[:, None, :], J)[:, 0]


def _damped_solve(A: np.ndarray, g: np.ndarray) -> np.ndarray:
    """A^{-1} g for a batch (N, K, K), (N, K); the pseudo-inverse where LAPACK meets an exact zero pivot."""
    try:
        return np.linalg.solve(A, g[..., None])[..., 0]
    except np.linalg.LinAlgError:
        return np.einsum("nij,nj->ni", np.linalg.pinv(A), g)


def gauss_newton(residual_and_jacobian, x0, tol: float = 1e-13, max_iter: int = 60, x_max: float = 1e3, classify: bool = True) -> SolveResult:
    """Solve e(x) = 0 in the least-squares sense for a batch, Levenberg-Marquardt damped.

    Parameters
    ----------
    residual_and_jacobian : callable (x (Na, K), index (Na,) int) -> (e (Na, M), J (Na, M, K)),
        J = de/dx; ``index`` names the batch rows being evaluated (targets differ per row).
    x0 : (N, K) start.
    tol : convergence on max |e|, in the units of e (choose it above rounding, ~1e-15 |x|).
    max_iter : cap on the trial steps per pose (accepted or rejected).
    x_max : an iterate with max |x| > x_max counts as diverged.
    classify : False skips the rank test that tells singular from unreachable (a polishing pass).

    Notes
    -----
    Step: dx = -(J^T J + mu max(diag J^T J) I)^{-1} J^T e; accepted when it lowers |e|^2
    (then mu /= 3), else mu *= 10. A pose whose damping exceeds its cap, whose residual is
    normal to the range of J (:data:`STATIONARY_COS`), or whose accepted step no longer moves
    x, is stationary: unreachable, or singular where J is rank deficient.
    """
    x = np.array(x0, dtype=float)
    N, K = x.shape
    status = np.full(N, MAX_ITERATIONS, dtype=np.int8)
    iterations = np.zeros(N, dtype=np.int32)
    residual = np.full(N, np.inf)
    if N == 0:
        return SolveResult(x, status, iterations, residual)
    active = np.arange(N)
    with np.errstate(invalid="ignore", over="ignore"):
        e, J = residual_and_jacobian(x, active)
    mu = np.full(N, _MU_START)
    for it in range(max_iter + 1):
        res = np.max(np.abs(e), axis=1) if e.shape[1] else np.zeros(active.size)
        residual[active] = res
        iterations[active] = it
        finite = np.isfinite(res) & np.isfinite(J).all(axis=(1, 2))
        status[active[~finite]] = NON_FINITE
        done = finite & (res <= tol)
        status[active[done]] = CONVERGED
        keep = finite & ~done
        if it == max_iter or not keep.any():
            break
        active, e, J, mu_a = active[keep], e[keep], J[keep], mu[active[keep]]
        A = np.matmul(np.swapaxes(J, 1, 2), J)  # J^T J: batched matmul, ~5x einsum for these sizes
        g = _transpose_times(J, e)
        scale = np.max(np.diagonal(A, axis1=1, axis2=2), axis=1)
        scale = np.where(scale > 0, scale, 1.0)
        step = -_damped_solve(A + (mu_a * scale)[:, None, None] * np.eye(K), g)
        trial = x[active] + step
        with np.errstate(invalid="ignore", over="ignore"):
            e_t, J_t = residual_and_jacobian(trial, active)
        cost, cost_t = np.sum(e * e, axis=1), np.sum(e_t * e_t, axis=1)
        accept = (cost_t < cost) & np.isfinite(J_t).all(axis=(1, 2))
        x[active[accept]] = trial[accept]
        e = np.where(accept[:, None], e_t, e)
        J = np.where(accept[:, None, None], J_t, J)
        mu_a = np.where(accept, np.maximum(mu_a / 3.0, _MU_MIN), mu_a * 10.0)
        mu[active] = mu_a
        res_now = np.max(np.abs(e), axis=1)
        away = np.max(np.abs(x[active]), axis=1) > x_max
        g_now = _transpose_times(J, e)
        with np.errstate(invalid="ignore", divide="ignore"):
            cosine = np.linalg.norm(g_now, axis=1) / (np.sqrt(np.sum(J * J, axis=(1, 2))) * np.linalg.norm(e, axis=1))
        stalled = (mu_a > _MU_MAX) | (cosine <= STATIONARY_COS) | (
            accept & (np.max(np.abs(step), axis=1) <= 1e-15 * (1.0 + np.max(np.abs(trial), axis=1)))
        )
        stalled &= ~away & (res_now > tol)
        status[active[away]] = DIVERGED
        if stalled.any():
            singular = rank_deficient(J[stalled]) if classify else False
            status[active[stalled]] = np.where(singular, SINGULAR, UNREACHABLE)
        go = ~(away | stalled)
        if not go.all():
            residual[active[~go]] = res_now[~go]
            iterations[active[~go]] = it + 1
            active, e, J = active[go], e[go], J[go]
        if active.size == 0:
            break
    return SolveResult(x, status, iterations, residual)
