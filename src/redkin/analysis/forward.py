"""Forward kinematics: the platform pose from actuator values by batched Newton (paper Sec. 2.2, Eq. 20).

:func:`forward_kinematics` solves the lengths of n legs (the non-redundant counterpart, square
Newton) or more (Gauss-Newton); :func:`least_squares_pose` fits the lengths of k > n legs that no
pose meets. Both use q(p) and J_b of :mod:`redkin.analysis.kinematics` and, with the compiled
backend, the kernels of :mod:`redkin.kernels.fk` and :mod:`redkin.kernels.motion` (tests hold the
paths equal). Failure is data: a status per pose (:data:`FK_STATUS`) whose "converged" means the
lengths are met within ``tol``; non-convergence is reported, never raised.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import validate
from ..errors import InputError
from ..core.linalg import inverse_or_singular_T
from ..kernels.backend import readonly
from .kinematics import (closure_failed_T, fast_model, general_state_T, inverse_jacobian_T, legs_T, platform_points_in_base_T,
                         require_model)
from ..model import Manipulator


#: Per-pose status of :func:`forward_kinematics` (codes in this order; append-only).
FK_STATUS = ("converged", "max_iterations", "singular", "non_finite", "diverged", "unreachable")
CONVERGED, MAX_ITERATIONS, SINGULAR, NON_FINITE, DIVERGED, UNREACHABLE = range(6)

#: An iterate has diverged when its residual exceeds this many times the model's size
#: (max |B_i| + max |A_i| + the largest target length): the platform left any sane range.
DIVERGE_FACTOR = 1e3
#: A chain model's Newton step into a pose where a leg or the motion does not close is halved at most this often.
MAX_HALVINGS = 20


@dataclass(frozen=True, eq=False)
class FKSolution:
    """Per-pose result of :func:`forward_kinematics`.

    p : (..., n) solution; where not converged the last iterate (for ``unreachable`` the
        least-squares stationary point), never to be used as if the lengths were met.
    success : (...,) bool, exactly ``status == converged``: max_i |q_i(p) - q_i| <= tol.
    iterations : (...,) int. residual : (...,) [m], max_i |q_i(p) - q_i| over the legs
    used, at the returned p. status : (...,) int code into :data:`FK_STATUS` (see
    :attr:`reason`). legs : the 0-based legs used, in the caller's order (the order of
    the lengths).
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
    q : (..., k) [m] lengths of the legs ``legs``, in that order (all m legs, in model
        order, when ``legs`` is None). Every entry must be finite (else InputError). A
        length <= 0 can never be met (q_i(p) >= 0, and 0 leaves the leg without a
        direction): that pose is reported ``unreachable`` at the start pose, not raised,
        so one bad sample never stops a batch.
    legs : k distinct 0-based leg indices in any order (as every leg in the Python API, e.g.
        :meth:`redkin.analysis.indices.LocalIndices.argmin_legs`; the command
        line's ``--legs`` counts from 1); ``q[..., j]`` is the length of leg ``legs[j]``. k = n: the non-redundant counterpart made of these legs (square Newton,
        Eq. 20). k > n: least squares over these legs (Gauss-Newton on the normal
        equations); for the best fit of lengths that no pose meets, see
        :func:`least_squares_pose`. k < n is underdetermined: error.
    start : start pose (n,) or (..., n) broadcastable to the batch of q (default the model's
        nominal pose); Newton finds the assembly mode nearest to it.
    tol : [m] > 0. Converged means the lengths are met: max_i |q_i(p) - q_i| <= tol, for
        the square and the least-squares solve alike. A least-squares solve whose
        Gauss-Newton step falls below ``tol`` (pose units) with the residual still above
        ``tol`` has reached a stationary point that does not meet the lengths: ``unreachable``.
    max_iter : integer >= 0, iteration cap per pose (the loop is always bounded).

    Notes
    -----
    Status per pose (:data:`FK_STATUS`): converged; max_iterations (cap reached);
    singular (J_b of the legs rank-deficient at an iterate); non_finite (overflow);
    diverged (residual beyond :data:`DIVERGE_FACTOR` x the model's size); unreachable (see
    ``tol``). Every pose is solved in the same vectorised loop; a pose that is decided
    leaves the active set. Non-convergence is reported per pose, never raised.

    Any model (chain legs, R actuators [rad], passive legs, a derived motion): the same Newton on
    q(p) with J_b of :func:`general_state_T`; a step into a pose where the motion or a leg does not
    close is halved (at most :data:`MAX_HALVINGS` times per pose, within ``max_iter``), then ``diverged``.
    """
    return _forward(model, q, legs, start, tol, max_iter, fit=False)


def least_squares_pose(
    model: Manipulator,
    q,
    legs=None,
    start=None,
    tol: float = 1e-12,
    max_iter: int = 30,
) -> FKSolution:
    """The pose that best fits the lengths of k > n legs in the least-squares sense.

    Where :func:`forward_kinematics` asks "which pose has these lengths?" (converged only
    when they are met), this asks "which pose minimises sum_i (q_i(p) - q_i)^2?", the
    all-position-controlled estimate of the redundant machine (the linear map J_t J_b^+,
    beside Eq. 25). Here ``converged`` means a stationary point was reached: the
    Gauss-Newton step fell below ``tol`` (pose units); ``residual`` [m] is the length
    mismatch max_i |q_i(p) - q_i| that remains there, which is expected to be non-zero.
    Arguments, shapes and the other statuses as :func:`forward_kinematics`; k >= n.
    """
    return _forward(model, q, legs, start, tol, max_iter, fit=True)


def _forward(model, q, legs, start, tol, max_iter, fit: bool) -> FKSolution:
    model = require_model(model)
    legs = tuple(range(model.m)) if legs is None else validate.legs_subset(legs, model.m)
    n, k = model.n, len(legs)
    if k < n:
        raise InputError(f"legs: {k} legs cannot fix {validate.a_or_an(f'{n}-DOF')} pose (need at least {n})")
    tol = validate.positive_number(tol, "tol", "m")
    max_iter = validate.count(max_iter, "max_iter", 0, 100_000)
    q = validate.finite_array(q, "q", k, f"(..., {k}) [m], the lengths of the 0-based legs {legs}")
    batch = q.shape[:-1]
    start = model.nominal_pose() if start is None else start
    start = validate.poses(start, model.parameterisation, "start")
    try:
        start = np.broadcast_to(start, batch + (n,))
    except ValueError:
        raise InputError(
            f"start: shape {start.shape} does not match the lengths' batch {batch}; "
            f"give one pose ({n},) or one per set of lengths {batch + (n,)}"
        ) from None
    plan = compiled_fk_plan(model, legs)
    if plan is not None:  # pose-first straight into the kernel (no transposed copies of the batch)
        # (N, n), C order (an F-ordered start would compile the kernel again), overwritten with the solutions
        P = np.array(start.reshape(-1, n), dtype=float, order="C")
        status, iterations, residual = _newton_distance_compiled(model, np.ascontiguousarray(q.reshape(-1, k), dtype=float), legs, P,
                                                                 tol, max_iter, fit, plan)
        pose = P.reshape(batch + (n,))
    else:
        target = q.reshape(-1, k).T  # (k, N)
        p = np.array(start.reshape(-1, n).T, dtype=float)  # (n, N)
        status, iterations, residual = _newton_T(model, target, legs, p, tol, max_iter, fit)
        pose = p.T.reshape(batch + (n,))
    return FKSolution(
        p=pose,
        success=(status == CONVERGED).reshape(batch),
        iterations=iterations.reshape(batch),
        residual=residual.reshape(batch),
        status=status.reshape(batch),
        legs=legs,
    )


def divergence_bound(model, legs, target) -> np.ndarray:
    """(N,) [m] the residual beyond which a Newton iterate has diverged: :data:`DIVERGE_FACTOR` x (the
    model's size + the largest target length), target (k, N) the lengths of ``legs``. The size is
    max |A_i| + max |B_i| for an explicit pattern of distance legs, else the largest joint coordinate
    (A_i, B_i, the chains' joint positions at the reference configuration, at least 1 m)."""
    size, absolute = divergence_size(model, legs)
    return DIVERGE_FACTOR * (size + np.max(np.abs(target) if absolute else target, axis=0, initial=0.0))  # (N,)


def divergence_size(model, legs) -> tuple[float, bool]:
    """(size [m], absolute) of :func:`divergence_bound`: the bound is DIVERGE_FACTOR x (size + max_j t_j),
    over |t_j| when ``absolute`` (models other than an explicit pattern of distance legs)."""
    idx = list(legs)
    A, B = model.platform_points[idx], model.base_points[idx]
    if not model.is_explicit_distance:  # size from the joints' positions at the reference configuration
        points = [np.abs(c.screw_axes[:, 3:]).max(initial=0.0) for c in (leg.chain for leg, d in zip(model.kernel_legs, model.distance_actuators) if not d)]
        return float(np.nanmax(np.concatenate((np.abs(A).ravel(), np.abs(B).ravel(), points, [1.0])))), True
    return float(np.max(np.linalg.norm(A, axis=1)) + np.max(np.linalg.norm(B, axis=1))), False


def compiled_fk_plan(model, legs):
    """(code, A (k, 3), B (k, 3), zeros of J_r (3, n), zeros of J_w (3, n)) for :func:`redkin.kernels.fk.newton_distance`
    when the compiled backend is on (:func:`redkin.kernels.compiled`) and the model's legs ``legs`` are distance legs
    on a pose the kernels know: an explicit pattern of :data:`redkin.kernels.fk_newton.FRAMES`, or a derived motion without
    constraining legs on the x-y-z-Rx-Ry-Rz description (x = p, the 6-UPS family); else None (the NumPy path)."""
    from ..kernels import compiled

    if not compiled():
        return None
    from ..chains.motion import XYZRxRyRz
    from ..model.pose import DerivedPose, PARAMETERISATIONS

    par = model.parameterisation
    if model.is_explicit_distance:
        codes = {cls: i for i, cls in enumerate(PARAMETERISATIONS[name] for name in ("z-beta-gamma", "xyz-fixed-angles", "x-y-phi", "xyz", "xyz-phi"))}
        code = codes.get(type(par))
        if code is None:
            return None
    elif (type(par) is DerivedPose and not par.motion.chains and type(par.motion.description) is XYZRxRyRz
          and list(par.motion.index_independent) == list(range(6)) and not model.passive_legs
          and all(model.distance_actuators)):
        code = 5
    else:
        return None
    idx = list(legs)
    zeros = par.structural_zeros if code != 5 else None
    zr, zw = zeros if zeros is not None else (np.zeros((3, model.n), bool),) * 2
    return (code, np.ascontiguousarray(model.platform_points[idx], float), np.ascontiguousarray(model.base_points[idx], float),
            np.ascontiguousarray(zr, bool), np.ascontiguousarray(zw, bool))


def _newton_distance_compiled(model, target_c, legs, P, tol, max_iter, fit, plan):
    """:func:`_newton_T` by :func:`redkin.kernels.fk.newton_distance` (a :func:`compiled_fk_plan` model), pose-first:
    target_c (N, k) [m] C order, P (N, n) C order, overwritten with the solutions. Returns status,
    iterations, residual."""
    from ..core.linalg import SINGULAR_RTOL
    from ..kernels import fk

    fk.use_threads(P.shape[0])
    met = target_c[:, 0] > 0  # a length <= 0 (or NaN) is never met (distance legs only here); column by column:
    for j in range(1, target_c.shape[1]):  # an all(axis=1) over 3 columns costs more than the solve's copies
        met &= target_c[:, j] > 0
    impossible = ~met
    code, A_k, B_k, zr, zw = plan
    size, absolute = divergence_size(model, legs)  # the kernel forms divergence_bound per solve
    return fk.newton_distance(*readonly(code, A_k, B_k, zr, zw, target_c), P, float(tol), int(max_iter), bool(fit), size, absolute,
                              DIVERGE_FACTOR, *readonly(impossible), SINGULAR_RTOL)  # P: in and out


def compiled_prs3_plan(model, legs):
    """The arrays of :func:`redkin.kernels.motion.newton_prs3` when the compiled backend is on and the model is
    a :func:`fast_model` on the 3-PRS derived motion (x-y-z-Rx-Ry-Rz, p = (z, alpha, beta), y = (x, y, gamma),
    three rail-link constraining legs; the 3-PRS-UPS family) whose chain legs are rail-link sliders, solved
    square (three legs); else None (the NumPy path). A tuple (motion, ref, tb, length, chain_geo, chain_sc,
    use, dist_A, dist_B) in the kernel's order."""
    from ..kernels import compiled

    if not compiled() or model.is_explicit_distance or model.n != 3 or len(legs) != 3 or not fast_model(model):
        return None
    from ..chains.closed_forms import RailLinkIK
    from ..chains.motion import XYZRxRyRz
    from ..model.pose import DerivedPose

    par = model.parameterisation
    if type(par) is not DerivedPose:
        return None
    mo = par.motion
    if not (mo.fast and type(mo.description) is XYZRxRyRz and len(mo.chains) == 3
            and list(mo.index_independent) == [2, 3, 4] and list(mo.index_dependent) == [0, 1, 5]):
        return None
    chain_of, geo, sc, dist_of = {}, [], [], {}
    for i, leg in enumerate(model.kernel_legs):
        if model.distance_actuators[i]:
            dist_of[i] = len(dist_of)
            continue
        cf = leg.chain.closed_form
        if not (type(cf) is RailLinkIK and cf.actuates(leg.chain)):
            return None
        chain_of[i] = len(geo)
        geo.append([cf.base_point, cf.rail, cf.hinge, cf.platform_point])
        sc.append([cf.length, cf.length**2, cf.mode, leg.chain.home_values[0], cf.slider0, 0.0])
    use = np.array([chain_of[i] if i in chain_of else -1 - dist_of[i] for i in legs], np.int64)
    dist = sorted(dist_of, key=dist_of.get)
    st = mo._stack
    c = np.ascontiguousarray
    return (c(np.stack((st.base, st.hinge, st.platform, st.rail)), float), c(mo.reference[mo.index_dependent], float),
            c(np.sum(st.hinge * st.base, axis=1), float), c(st.length, float), c(np.array(geo, float).reshape(-1, 4, 3)),
            c(np.array(sc, float).reshape(-1, 6)), use, c(model.platform_points[dist], float).reshape(-1, 3),
            c(model.base_points[dist], float).reshape(-1, 3))


def _newton_prs3_T(model, target, legs, p, tol, max_iter, plan):
    """:func:`_newton_T` of a :func:`compiled_prs3_plan` model by :func:`redkin.kernels.motion.newton_prs3`, in place
    on p (n, N); a pose whose motion Newton does not settle at some iterate (the damped Gauss-Newton's case)
    is solved again by the NumPy path from its start. Returns status, iterations, residual."""
    from ..chains.solve import RANK_RTOL
    from ..core.linalg import SINGULAR_RTOL
    from ..kernels import fk
    from ..kernels.motion import newton_prs3

    motion, ref, tb, length, geo, sc, use, dist_A, dist_B = plan
    size, absolute = divergence_size(model, legs)
    fk.use_threads(target.shape[1])
    P = np.ascontiguousarray(p.T)  # (a view of p where p is the transpose of a C-order array)
    start = P.copy()
    # the motion as DerivedPose.motion_T solves it (solve_T: tol 1e-13, 60 iterations -> 12 Newton steps, step_tol
    # 1e-14, y_max 1e3); the sliders as fast_state_T (actuation_T: tol 1e-12); the divergence bound and the
    # impossible lengths (divergence_bound, target <= 0 of a distance leg) per solve in the kernel
    status, iterations, residual, again = newton_prs3(
        P, *readonly(np.ascontiguousarray(target.T)), float(size), bool(absolute), DIVERGE_FACTOR, float(tol), int(max_iter),
        MAX_HALVINGS, *readonly(motion, ref, tb, length), 12, SINGULAR_RTOL,
        *readonly(geo, sc, np.array([1e-12, 1e-13, 1e-14, 1e3])), RANK_RTOL, *readonly(use, dist_A, dist_B))  # P: in and out
    p[...] = P.T
    again = np.flatnonzero(again)
    if again.size:
        p_again = np.ascontiguousarray(start[again].T)
        st, it, rs = _newton_T(model, target[:, again], legs, p_again, tol, max_iter, compiled_general=False)
        p[:, again], status[again], iterations[again], residual[again] = p_again, st, it, rs
    return status, iterations, residual


def _newton_T(model, target, legs, p, tol, max_iter, fit: bool = False, compiled_general: bool = True):
    """Batched Newton / Gauss-Newton in place on p (n, N); returns status, iterations, residual.

    Each pass evaluates the residual at the current iterate and decides every active pose
    (converged / non_finite / diverged / unreachable) before stepping, so the residual
    reported is always the one at the returned pose. ``fit``: a least-squares stationary
    point counts as converged (:func:`least_squares_pose`), not as unreachable.
    ``compiled_general``: a model of :func:`compiled_prs3_plan` runs its compiled kernel (tests hold the two equal).
    """
    n, k, N = model.n, len(legs), target.shape[1]
    idx = list(legs)  # the caller's order: row j of everything below is leg legs[j]
    general = not model.is_explicit_distance
    A, B = model.platform_points[idx], model.base_points[idx]
    frames = model.parameterisation.frames_T
    square = k == n
    distance = np.array([not hasattr(model.kernel_legs[i], "chain") for i in idx])
    plan = compiled_fk_plan(model, legs)
    if plan is not None:  # the compiled kernel of the same Newton (kernels.fk; tests hold the two equal)
        P = np.ascontiguousarray(p.T)
        status, iterations, residual = _newton_distance_compiled(model, np.ascontiguousarray(target.T), legs, P, tol, max_iter, fit, plan)
        p[...] = P.T
        return status, iterations, residual
    prs3 = compiled_prs3_plan(model, legs) if compiled_general and square and not fit else None
    if prs3 is not None:
        return _newton_prs3_T(model, target, legs, p, tol, max_iter, prs3)
    bound = divergence_bound(model, legs, target)
    impossible = ~(target[distance] > 0).all(axis=0)  # a length <= 0 is never met
    status = np.full(N, MAX_ITERATIONS, dtype=np.int8)
    iterations = np.zeros(N, dtype=np.int32)
    residual = np.full(N, np.inf)
    stalled = np.zeros(N, bool)  # least squares: the last step was below tol
    active = np.arange(N)
    last_step = np.zeros((n, N))
    halvings = np.zeros(N, np.int32)
    for it in range(max_iter + 1):
        if active.size == 0:
            break
        if general:  # q(p) and J_b of any model; a pose where the motion or a leg does not close has left the region
            st = general_state_T(model, p[:, active], joints=False)
            qa, J_general = st["q"][idx], st["J_b"][idx]
            off = closure_failed_T(st) & np.isfinite(p[:, active]).all(axis=0)
        else:
            r, R, J_r, J_w = frames(p[:, active])
            a = platform_points_in_base_T(R, A)
            qa, w = legs_T(r, a, B)
        res = qa - target[:, active]  # (k, Na)
        res_max = np.max(np.abs(res), axis=0)
        residual[active] = res_max
        iterations[active] = it
        decided = np.full(active.size, MAX_ITERATIONS, dtype=np.int8)
        finite = np.isfinite(res_max)
        decided[~finite] = NON_FINITE
        if general:  # an iterate that left the region where the legs close: halve its last step (bounded)
            back = off & (halvings[active] < MAX_HALVINGS) & (it > 0)
            decided[off & ~back] = DIVERGED
            if back.any():
                ids = active[back]
                last_step[:, ids] *= 0.5
                p[:, ids] -= last_step[:, ids]
                halvings[ids] += 1
                decided[back] = MAX_ITERATIONS
        decided[finite & (res_max > bound[active])] = DIVERGED
        converged = res_max <= tol
        decided[converged] = CONVERGED
        decided[stalled[active] & finite & ~converged & (res_max <= bound[active])] = CONVERGED if fit else UNREACHABLE
        decided[impossible[active]] = UNREACHABLE
        status[active] = decided
        keep = decided == MAX_ITERATIONS
        if it == max_iter or not keep.any():
            break
        if general:  # poses that just backtracked take no Newton step from their undefined iterate
            held = back[keep]
            active, res, J = active[keep], res[:, keep], np.where(back[keep], 0.0, J_general[..., keep])
            res = np.where(held, 0.0, res)
            J = np.where(held, np.eye(J.shape[0], J.shape[1])[..., None], J)
        else:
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
        singular |= ~np.isfinite(step).all(axis=0)
        status[active[singular]] = SINGULAR
        if singular.any():
            active, step = active[~singular], step[:, ~singular]
        p[:, active] += step
        if general:
            moved = ~held[~singular] if singular.any() else ~held
            last_step[:, active[moved]] = step[:, moved]
        if not square:  # a negligible Gauss-Newton step: a stationary point of the least squares
            stalled[active] = np.max(np.abs(step), axis=0) <= tol
            if general:  # a pose held after a halving has not reached one
                stalled[active[~moved]] = False
    return status, iterations, residual
