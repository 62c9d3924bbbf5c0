"""Leg inverse kinematics: the joint coordinates that close a chain on a given platform frame.

``solve_leg_ik`` is the general batched damped Newton for any chain (the closure
T(theta) = (R, r) of :mod:`redkin.chains.chain`, 6 equations in k unknowns, least squares
when k < 6); ``leg_ik`` uses the chain's closed-form accelerator when it has one
(:mod:`redkin.chains.closed_forms`), which a test holds equal to the general solve.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from .chain import Chain
from .se3 import frame_error, point_jacobian
from .solve import CONVERGED, NON_FINITE, STATUS, UNREACHABLE, gauss_newton


@dataclass(frozen=True, eq=False)
class LegIKSolution:
    """Per-pose result of leg inverse kinematics.

    theta : (..., k) PoE joint coordinates (the last iterate where not converged; joint
        values are ``chain.values(theta)``). status : (...) int8 into :data:`STATUS`.
    success : (...) bool. iterations : (...) int (0 for a closed form). residual : (...),
    max |e| of the frame error (rotation vector [rad], position [m]) of T(theta) against (R, r).
    """

    theta: np.ndarray
    status: np.ndarray
    iterations: np.ndarray
    residual: np.ndarray

    @property
    def success(self) -> np.ndarray:
        return self.status == CONVERGED

    @property
    def reason(self):
        return np.asarray(STATUS, dtype=object)[self.status]


def platform_frames(R, r) -> tuple[np.ndarray, np.ndarray, tuple]:
    """Validated platform frames R (..., 3, 3), r (..., 3) broadcast to one batch shape."""
    try:
        R = np.asarray(R, dtype=float)
        r = np.asarray(r, dtype=float)
    except (TypeError, ValueError):
        raise InputError("platform frame: expected R (..., 3, 3) and r (..., 3) [m] of numbers") from None
    if R.shape[-2:] != (3, 3) or r.shape[-1:] != (3,):
        raise InputError(f"platform frame: expected R (..., 3, 3) and r (..., 3) [m], got {R.shape} and {r.shape}")
    try:
        batch = np.broadcast_shapes(R.shape[:-2], r.shape[:-1])
    except ValueError:
        raise InputError(f"platform frame: batch shapes of R {R.shape} and r {r.shape} do not broadcast") from None
    finite = np.isfinite(R).all(axis=(-2, -1))
    off = np.abs(np.swapaxes(R, -1, -2) @ R - np.eye(3)).max(axis=(-2, -1)) > 1e-9
    if np.any(finite & (off | (np.linalg.det(np.where(finite[..., None, None], R, np.eye(3))) < 0))):
        raise InputError("platform frame: R: expected rotation matrices (orthonormal, det +1)")
    return np.broadcast_to(R, batch + (3, 3)), np.broadcast_to(r, batch + (3,)), batch


def start_values(start, batch: tuple, k: int, what: str) -> np.ndarray:
    """A start (k,) or (..., k) broadcast to the batch and flattened to (N, k)."""
    try:
        return np.broadcast_to(np.asarray(start, float), batch + (k,)).reshape(-1, k)
    except (TypeError, ValueError):
        raise InputError(f"{what}: expected ({k},) or (..., {k}) numbers matching the batch {batch}") from None


def closure_residual(chain: Chain, theta, R, r) -> tuple[np.ndarray, np.ndarray]:
    """Frame error of the leg against the platform and its Jacobian in theta.

    theta (..., k); R (..., 3, 3); r (..., 3) -> e (..., 6) = (log(R_leg R^T), r_leg - r),
    de/dtheta (..., 6, k) = the point Jacobian (omega, r') of the leg's end at r_leg
    (exact at e = 0, first order elsewhere).
    """
    R_l, r_l, J_s = chain.forward_with_jacobian(theta)
    return frame_error(R_l, r_l, R, r), point_jacobian(J_s, r_l)


def frame_residual(chain: Chain, theta, R, r) -> np.ndarray:
    """max |e| (...) of the frame error of T(theta) against (R, r) (rotation [rad], position [m])."""
    R_l, r_l = chain.forward(theta)
    return np.max(np.abs(frame_error(R_l, r_l, R, r)), axis=-1)


def verified(chain: Chain, theta, R, r, tol: float) -> LegIKSolution:
    """A closed form's coordinates theta (..., k) at frames R (..., 3, 3), r (..., 3) [m] with their status by
    forward kinematics of the leg: converged where the frame error is <= ``tol``, else unreachable (or
    non_finite for NaN/inf input); residual +inf where theta is not finite."""
    residual = frame_residual(chain, np.nan_to_num(theta, nan=0.0), R, r)
    finite_in = np.isfinite(R).all(axis=(-2, -1)) & np.isfinite(r).all(axis=-1)
    ok = np.isfinite(theta).all(axis=-1) & (residual <= tol)
    status = np.where(ok, CONVERGED, np.where(finite_in, UNREACHABLE, NON_FINITE)).astype(np.int8)
    residual = np.where(np.isfinite(theta).all(axis=-1), residual, np.inf)
    return LegIKSolution(theta=theta, status=status, iterations=np.zeros(status.shape, np.int32), residual=residual)


def helical_turns(chain: Chain, theta, R, r, helical: list) -> np.ndarray:
    """theta (N, k) with each helical coordinate in ``helical`` moved by the whole turns 2 pi n that best
    remove the position error along its axis (n = round(-(r_leg - r) . axis / (2 pi pitch))); where the
    wrapped rotation error has already closed, only the translation pitch x 2 pi n is left."""
    theta = np.array(theta, float)
    R_l, r_l, J_s = chain.forward_with_jacobian(theta)
    miss = r - r_l  # (N, 3)
    for c in helical:
        pitch = chain.primitives[c].pitch
        turns = np.rint(np.einsum("ni,ni->n", miss, J_s[:, :3, c]) / (2.0 * np.pi * pitch))
        theta[:, c] += 2.0 * np.pi * turns
    return theta


def solve_leg_ik(chain: Chain, R, r, start=None, tol: float = 1e-13, max_iter: int = 60) -> LegIKSolution:
    """General leg inverse kinematics by batched damped Newton (:func:`~redkin.chains.solve.gauss_newton`).

    Parameters
    ----------
    R : (..., 3, 3), r : (..., 3) [m] the platform frame(s) in the base frame.
    start : (..., k) or (k,) start coordinates (default the reference configuration, 0):
        Newton finds the branch (working mode) nearest to it.
    tol : on the frame error, max |e| (rotation vector [rad] and position [m]).

    Notes
    -----
    Status per pose: converged; unreachable where no coordinates close the chain on (R, r)
    (a pose off the leg's motion manifold, or out of reach); singular; max_iterations; ...
    """
    R, r, batch = platform_frames(R, r)
    k = chain.n_coords
    Rf, rf = R.reshape(-1, 3, 3), r.reshape(-1, 3)
    x0 = np.zeros((Rf.shape[0], k)) if start is None else start_values(start, batch, k, f"{chain.name}: start")

    def residual_and_jacobian(theta, index):
        return closure_residual(chain, theta, Rf[index], rf[index])

    sol = gauss_newton(residual_and_jacobian, x0, tol=tol, max_iter=max_iter)
    helical = [c for c, p in enumerate(chain.primitives) if p.letter == "H"]
    failed = np.flatnonzero(sol.status != 0)
    if helical and failed.size:  # the rotation error wraps at pi: past half a turn, Newton stops whole turns short
        x1 = helical_turns(chain, sol.x[failed], Rf[failed], rf[failed], helical)
        again = gauss_newton(lambda theta, index: closure_residual(chain, theta, Rf[failed][index], rf[failed][index]),
                             x1, tol=tol, max_iter=max_iter)
        better = again.status == 0
        for name in ("x", "status", "iterations", "residual"):
            getattr(sol, name)[failed[better]] = getattr(again, name)[better]
    return LegIKSolution(
        theta=sol.x.reshape(batch + (k,)),
        status=sol.status.reshape(batch),
        iterations=sol.iterations.reshape(batch),
        residual=sol.residual.reshape(batch),
    )


def leg_ik(chain: Chain, R, r, tol: float = 1e-13, **newton) -> LegIKSolution:
    """Leg IK: the chain's closed form when it has one, else :func:`solve_leg_ik`."""
    if chain.closed_form is not None:
        return chain.closed_form.solve(chain, R, r, tol=tol)
    return solve_leg_ik(chain, R, r, tol=tol, **newton)
