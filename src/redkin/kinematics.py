"""Inverse kinematics, Jacobians and forward kinematics (paper Sec. 2.2, Eqs. 5-18).

Shapes: p (..., n) poses; q (..., m) leg lengths [m]; w (..., m, 3) unit leg
directions; J_b (..., m, n) inverse Jacobian (q' = J_b p', Eq. 15); J_t
(..., 3, n) TCP Jacobian (r_t' = J_t p', Eq. 16). Vectors are expressed in the
base frame; velocities follow the order of p.

Array-level kernels (``leg_vectors``, ``inverse_jacobian_rows``,
``tcp_jacobian_from``) take plain arrays and broadcast over leading axes of the
geometry too, which lets design studies evaluate many designs in one call.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import checks
from .core.linalg import inverse_or_singular
from .core.rotations import cross
from .model import Manipulator

# ---------------------------------------------------------------- array kernels


def platform_points_in_base(R: np.ndarray, A: np.ndarray) -> np.ndarray:
    """a_i = R A_i: (..., 3, 3), (..., m, 3) -> (..., m, 3) [m]."""
    return np.matmul(A, np.swapaxes(R, -1, -2))


def leg_vectors(r: np.ndarray, a: np.ndarray, B: np.ndarray) -> np.ndarray:
    """q_i w_i = r + a_i - b_i (Eq. 7): r (..., 3), a (..., m, 3), B (..., m, 3) -> (..., m, 3) [m]."""
    return r[..., None, :] + a - B


def lengths_and_directions(d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """q_i = ||d_i|| (Eq. 8) and w_i = d_i / q_i (Eq. 9): (..., m, 3) -> (..., m), (..., m, 3)."""
    q = np.sqrt(np.einsum("...i,...i->...", d, d))
    with np.errstate(divide="ignore", invalid="ignore"):
        w = d / q[..., None]
    return q, w


def inverse_jacobian_rows(w, a, J_r, J_w) -> np.ndarray:
    """J_b rows w_i^T (J_r - [a_i x] J_w) (Eq. 14) = w_i^T J_r + (a_i x w_i)^T J_w.

    w, a : (..., m, 3); J_r, J_w : (..., 3, n) -> (..., m, n).
    """
    return np.matmul(w, J_r) + np.matmul(cross(a, w), J_w)


def tcp_jacobian_from(J_r, J_w, t) -> np.ndarray:
    """J_t = J_r - [t x] J_w (Eq. 16): (..., 3, n), (..., 3, n), t (..., 3) -> (..., 3, n)."""
    # column j: J_r e_j - t x (J_w e_j) = J_r e_j + (J_w e_j) x t
    return J_r + np.swapaxes(cross(np.swapaxes(J_w, -1, -2), t[..., None, :]), -1, -2)


# ---------------------------------------------------------------- model level


@dataclass(frozen=True, eq=False)
class KinematicState:
    """Everything the indices need at a batch of poses (one evaluation, shared).

    p (..., n); r (..., 3) [m]; R (..., 3, 3); J_r, J_w (..., 3, n);
    a (..., m, 3) [m] platform joint centres R A_i; q (..., m) [m]; w (..., m, 3);
    J_b (..., m, n); t (..., 3) [m] tool vector R tool; tcp (..., 3) [m]; J_t (..., 3, n).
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


def kinematic_state(model: Manipulator, p, validate: bool = True) -> KinematicState:
    """Inverse kinematics, J_b, TCP and J_t at poses p (..., n), in one pass."""
    p = checks.poses(p, model.parameterisation) if validate else np.asarray(p, float)
    r, R, J_r, J_w = model.parameterisation.frames(p)
    a = platform_points_in_base(R, model.platform_points)
    q, w = lengths_and_directions(leg_vectors(r, a, model.base_points))
    J_b = inverse_jacobian_rows(w, a, J_r, J_w)
    t = R @ model.tool
    return KinematicState(p, r, R, J_r, J_w, a, q, w, J_b, t, r + t, tcp_jacobian_from(J_r, J_w, t))


def inverse_kinematics(model: Manipulator, p) -> tuple[np.ndarray, np.ndarray]:
    """Leg lengths q (..., m) [m] and unit directions w (..., m, 3) at poses p (..., n), Eqs. (7)-(9)."""
    p = checks.poses(p, model.parameterisation)
    r, R, _, _ = model.parameterisation.frames(p)
    a = platform_points_in_base(R, model.platform_points)
    return lengths_and_directions(leg_vectors(r, a, model.base_points))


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
    def reason(self) -> np.ndarray:
        """Status names (..., ) of str."""
        return np.asarray(FK_STATUS, dtype=object)[self.status]

    @property
    def failures(self) -> int:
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
    q_target = q.reshape(-1, k)
    N = q_target.shape[0]
    start = model.nominal_pose() if start is None else start
    start = checks.poses(start, model.parameterisation, "start")
    p = np.array(np.broadcast_to(start, batch + (n,)).reshape(-1, n), dtype=float)

    A, B = model.platform_points[list(legs)], model.base_points[list(legs)]
    frames = model.parameterisation.frames
    status = np.full(N, MAX_ITERATIONS, dtype=np.int8)
    iterations = np.zeros(N, dtype=np.int32)
    residual = np.full(N, np.inf)
    active = np.arange(N)
    for it in range(max_iter + 1):
        if active.size == 0:
            break
        pa = p[active]
        r, R, J_r, J_w = frames(pa)
        a = platform_points_in_base(R, A)
        qa, w = lengths_and_directions(leg_vectors(r, a, B))
        res = qa - q_target[active]
        res_max = np.max(np.abs(res), axis=-1)
        residual[active] = res_max
        iterations[active] = it
        finite = np.isfinite(res_max)
        status[active[~finite]] = NON_FINITE
        done = finite & (res_max <= tol) if k == n else np.zeros_like(finite)
        status[active[done]] = CONVERGED
        keep = finite & ~done
        if it == max_iter:
            break
        active, res, J = active[keep], res[keep], None
        if active.size == 0:
            break
        J = inverse_jacobian_rows(w[keep], a[keep], J_r[keep], J_w[keep])
        if k == n:
            J_inv, singular = inverse_or_singular(J)
            step = -np.einsum("...ij,...j->...i", J_inv, res)
        else:
            Jt = np.swapaxes(J, -1, -2)
            N_inv, singular = inverse_or_singular(Jt @ J)
            step = -np.einsum("...ij,...j->...i", N_inv, np.einsum("...ij,...j->...i", Jt, res))
        status[active[singular]] = SINGULAR
        ok = ~singular
        active, step = active[ok], step[ok]
        p[active] += step
        if k > n:  # least squares: converged when the Gauss-Newton step is negligible
            small = np.max(np.abs(step), axis=-1) <= tol
            status[active[small]] = CONVERGED
            iterations[active[small]] = it + 1
            active = active[~small]
    if k > n:  # report the residual at the final iterate
        r, R, _, _ = frames(p)
        qa, _ = lengths_and_directions(leg_vectors(r, platform_points_in_base(R, A), B))
        residual = np.max(np.abs(qa - q_target), axis=-1)
    return FKSolution(
        p=p.reshape(batch + (n,)),
        success=(status == CONVERGED).reshape(batch),
        iterations=iterations.reshape(batch),
        residual=residual.reshape(batch),
        status=status.reshape(batch),
        legs=legs,
    )
