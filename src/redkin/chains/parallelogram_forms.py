"""Closed form of an arm with a parallelogram forearm: R-R-Pa-R (Delta) and P-R-Pa-R (Orthoglide) legs.

The leg (docs/reference-machines.md, delta-4 and orthoglide-3PRPaR): an actuated shoulder, a revolute
about S (axis omega) or a slider from E0 along e, carries the elbow E; an elbow revolute at E, a planar
parallelogram Pa (:class:`~redkin.chains.joints.Parallelogram`: its far link translates on a circle of
radius L = |link| about E) and a platform revolute at W = r + R A. The revolutes' axes are parallel, so the
platform may translate (and turn about that axis) and the forearm end W is a known point: the leg closes
where |W - E| = L, one equation in the actuator value (the classic Delta / Orthoglide inverse kinematics,
R. Clavel, ISIR 1988; D. Chablat and P. Wenger, IEEE T-RA 19(3), 2003):

* R shoulder: E - S = u_par + cos t u_perp + sin t (omega x u), u = E0 - S, so with w = W - S
  a cos t + b sin t = c, a = w . u_perp, b = w . (omega x u), c = (|w|^2 + |u|^2 - L^2) / 2 - w . u_par;
  cos t = (a c - mode b sqrt(a^2 + b^2 - c^2)) / (a^2 + b^2), sin t likewise (no trig call), t = atan2;
* P shoulder: E = E0 + t e, t = h + mode sqrt(L^2 - |w - h e|^2), w = W - E0, h = w . e.

mode (+1 or -1) is the branch through the reference configuration (t = 0), the one the general Newton
of :func:`~redkin.chains.ik.solve_leg_ik` reaches from the home values (unnamed: a leg's ``mode`` stays a
free label). The actuation wrench is the force
along the forearm d = W - E through E and W (reciprocal to both hinges and to the parallelogram's
translation, normal to the bars), so t' = d^T (J_r - [R A x] J_w) p' / (d . E_t) with E_t = omega x (E - S)
(R) or e (P): the leg's row of J_b, equal to the Joshi-Tsai row of :mod:`redkin.chains.actuation` (tested).
The passive joints (:meth:`ArmParallelogramIK.solve`): the elbow and the parallelogram turn the reference
link onto the forearm (subproblem 2, the branch nearest the reference), the platform revolute takes the rest.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.rotations import cross
from .chain import Chain
from .ik import LegIKSolution, platform_frames, verified
from .se3 import rodrigues
from .solve import CONVERGED, NON_FINITE, RANK_RTOL, SINGULAR, UNREACHABLE
from .subproblems import rotate_onto_two, rotation_angles


def _dot3(x, y):
    """x . y written out, (x0 y0 + x1 y1) + x2, for x (3, ...) and y (3,) or (3, ...): the compiled kernel's order."""
    return x[0] * y[0] + x[1] * y[1] + x[2] * y[2]


@dataclass(frozen=True, eq=False)
class ArmParallelogramIK:
    """Closed form of X (R shoulder or P slider, coordinate 0) - R (elbow) - Pa - R (platform), see the module.

    slider : True for a P shoulder. base_point : (3,) [m] S on the shoulder axis (R) or E0, the elbow at
    the reference (P). axis : (3,) unit omega (R) or e (P). u_par, u_perp, omega_u : (3,) [m] the parts of
    u = E0 - S along omega and normal to it, and omega x u (R; zeros for P). platform_point : (3,) [m] A in
    the platform frame. length : L [m]. mode : +1 / -1. hinge : (3,) unit, the platform revolute's axis (the
    revolutes' common direction); hinge_home : home_R^T hinge (the platform closes where R hinge_home =
    hinge). elbow_axis, pa_axis : (3,) unit, and link : (3,) [m] the parallelogram's bars at the reference
    (for the passive joints).
    """

    slider: bool
    base_point: np.ndarray
    axis: np.ndarray
    u_par: np.ndarray
    u_perp: np.ndarray
    omega_u: np.ndarray
    platform_point: np.ndarray
    length: float
    mode: float
    hinge: np.ndarray
    hinge_home: np.ndarray
    elbow_axis: np.ndarray
    pa_axis: np.ndarray
    link: np.ndarray

    @property
    def half_u2_minus_l2(self) -> float:
        """(|u|^2 - L^2) / 2 [m^2] of the R shoulder's equation (u = E0 - S)."""
        u = self.u_par + self.u_perp
        return 0.5 * float(u @ u) - 0.5 * self.length**2

    def elbow_T(self, r, R):
        """The shoulder's coordinate and the forearm, pose-last: r (3, N) [m], R (3, 3, N) ->
        t (N,) [rad or m] (NaN where |W - E| = L has no real solution), cos t, sin t (N,) (R shoulder;
        ones and zeros for P), d = W - E (3, N) [m], E_t (3, N) the elbow's velocity per unit t' and
        RA = R A (3, N) [m]."""
        RA = R[:, 0] * self.platform_point[0] + R[:, 1] * self.platform_point[1] + R[:, 2] * self.platform_point[2]
        w = r + RA - self.base_point[:, None]
        with np.errstate(invalid="ignore", divide="ignore"):
            if self.slider:
                e = self.axis[:, None]
                h = _dot3(w, self.axis)
                x = w - h * e
                t = h + self.mode * np.sqrt(self.length**2 - _dot3(x, x))
                d = w - t * e
                return t, np.ones_like(t), np.zeros_like(t), d, np.broadcast_to(e, d.shape), RA
            a, b = _dot3(w, self.u_perp), _dot3(w, self.omega_u)
            c = 0.5 * _dot3(w, w) + self.half_u2_minus_l2 - _dot3(w, self.u_par)
            rho2 = a * a + b * b
            root = np.sqrt(rho2 - c * c)
            cos_t = (a * c - self.mode * b * root) / rho2
            sin_t = (b * c + self.mode * a * root) / rho2
            up, uq, uo = (v[:, None] for v in (self.u_par, self.u_perp, self.omega_u))
            d = w - (up + cos_t * uq + sin_t * uo)
            E_t = cos_t * uo - sin_t * uq  # omega x (E - S): omega x u_perp = omega x u, omega x (omega x u) = -u_perp
            return np.arctan2(sin_t, cos_t), cos_t, sin_t, d, E_t, RA

    def actuates(self, chain: Chain) -> bool:
        """True when :meth:`actuation_T` holds for the chain: its shoulder (coordinate 0) is the actuator."""
        return chain.actuated == 0

    def actuation_T(self, chain: Chain, r, R, J_r, J_w, tol: float = 1e-12):
        """Actuator value, J_b row and status of the leg, pose-last, in closed form (see the module).

        r (3, N) [m], R (3, 3, N), J_r, J_w (3, n, N) of the platform motion -> value (N,) [rad or m]
        (home value + t), row (n, N) = d^T (J_r - [R A x] J_w) / (d . E_t), status (N,) into
        :data:`~redkin.chains.solve.STATUS`: unreachable where |W - E| = L has no solution or the platform
        turns about another axis than the hinges' (|R hinge_home - hinge| > ``tol``); singular where
        |d . E_t| <= RANK_RTOL L |E_t| (the forearm normal to the elbow's path: the actuator cannot push).
        """
        t, _, _, d, E_t, RA = self.elbow_T(r, R)
        g = self.hinge_home
        turned = np.maximum(np.maximum(np.abs(_dot3(R[0], g) - self.hinge[0]), np.abs(_dot3(R[1], g) - self.hinge[1])),
                            np.abs(_dot3(R[2], g) - self.hinge[2]))
        finite = np.isfinite(r).all(axis=0) & np.isfinite(R).all(axis=(0, 1))
        closed = finite & np.isfinite(t) & (turned <= tol)
        power = _dot3(d, E_t)
        singular = closed & ~(np.abs(power) > self.singular_power)
        dxa = cross(d, RA, axis=0)
        n = J_r.shape[1]
        row = np.empty((n, t.shape[0]))
        with np.errstate(invalid="ignore", divide="ignore"):
            for j in range(n):  # d^T J_r - (d x R A)^T J_w, written out (the kernel's order)
                row[j] = ((d[0] * J_r[0, j] - dxa[0] * J_w[0, j]) + (d[1] * J_r[1, j] - dxa[1] * J_w[1, j])
                          + (d[2] * J_r[2, j] - dxa[2] * J_w[2, j])) / power
        row[:, singular | ~closed] = np.nan
        value = np.where(closed, chain.home_values[0] + t, np.nan)
        status = np.where(closed, np.where(singular, SINGULAR, CONVERGED), np.where(finite, UNREACHABLE, NON_FINITE))
        return value, row, status.astype(np.int8)

    @property
    def singular_power(self) -> float:
        """The threshold of |d . E_t| [m^2] below which the row is singular: RANK_RTOL L |E_t|."""
        return RANK_RTOL * self.length * (1.0 if self.slider else float(np.linalg.norm(self.u_perp)))

    def solve(self, chain: Chain, R, r, tol: float = 1e-13) -> LegIKSolution:
        """Every joint coordinate (N..., 4) at platform frames R (..., 3, 3), r (..., 3) [m], verified by
        forward kinematics (:func:`~redkin.chains.ik.verified`)."""
        R, r, batch = platform_frames(R, r)
        Rf, rf = R.reshape(-1, 3, 3), r.reshape(-1, 3)
        t, cos_t, sin_t, d, _, _ = self.elbow_T(rf.T, np.moveaxis(Rf, 0, -1))
        d = d.T  # (N, 3) the forearm
        if self.slider:
            Rs = np.broadcast_to(np.eye(3), Rf.shape)
        else:
            Rs = rodrigues(self.axis, np.arctan2(sin_t, cos_t))
            d = np.einsum("nji,nj->ni", Rs, d)  # Rot(omega, t)^T d
        best = None
        for branch in (1.0, -1.0):  # Rot(elbow, t1) Rot(pa, t2) link = d, the branch nearest the reference
            t1, t2 = rotate_onto_two(self.elbow_axis, self.pa_axis, self.link, d, branch)
            pair = np.stack((t1, t2), axis=-1)
            if best is None:
                best = pair
            else:
                size, size_best = np.max(np.abs(pair), axis=-1), np.max(np.abs(best), axis=-1)
                best = np.where(((size < size_best) | (np.isnan(size_best) & ~np.isnan(size)))[:, None], pair, best)
        Rb = Rs @ rodrigues(self.elbow_axis, best[:, 0])
        rest = np.swapaxes(Rb, -1, -2) @ Rf @ chain.home_R.T
        theta = np.concatenate((t[:, None], best, rotation_angles(self.hinge[None], rest)), axis=-1)
        return verified(chain, theta.reshape(batch + (4,)), R, r, tol)


def _parallel(a, b, tol=1e-9) -> bool:
    return bool(np.linalg.norm(cross(a, b)) <= tol * max(np.linalg.norm(a) * np.linalg.norm(b), 1e-300))


def recognise_arm_parallelogram(chain, joints, A_of):
    """:class:`ArmParallelogramIK` of a chain R-R-Pa-R or P-R-Pa-R (joints with coordinates) whose revolutes
    are parallel, the parallelogram's axis normal to them, its bars from the elbow to the platform
    revolute, and the reference configuration off the leg's singularity; else None."""
    if [j.letter for j in joints][1:] != ["R", "Pa", "R"] or joints[0].letter not in "RP":
        return None
    first, elbow, pa, last = joints
    slider = first.letter == "P"
    L = float(np.linalg.norm(pa.link))
    E0, W0, hinge = elbow.point, last.point, elbow.axis
    if (not _parallel(hinge, last.axis) or (not slider and not _parallel(first.axis, hinge))
            or abs(float(pa.axis @ hinge)) > 1e-9 or np.linalg.norm(E0 + pa.link - W0) > 1e-9 * L):
        return None
    if slider:
        axis, S = first.direction, E0
        zero = np.zeros(3)
        u_par = u_perp = omega_u = zero
        along = float(pa.link @ axis)  # h at the reference; 0: the forearm normal to the rail (singular)
    else:
        axis, S = first.axis, first.point
        u = E0 - S
        u_par = float(u @ axis) * axis
        u_perp, omega_u = u - u_par, cross(axis, u)
        if np.linalg.norm(u_perp) <= 1e-9 * L:
            return None
        along = float((W0 - S) @ omega_u)  # b at the reference
    if abs(along) <= 1e-9 * L * (1.0 if slider else float(np.linalg.norm(u_perp))):
        return None
    return ArmParallelogramIK(slider, S, axis, u_par, u_perp, omega_u, A_of(W0), L, -1.0 if along > 0 else 1.0,
                              last.axis, chain.home_R.T @ last.axis, hinge, pa.axis, pa.link)
