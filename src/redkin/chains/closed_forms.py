"""Closed-form leg inverse kinematics (registered accelerators) and the chains they solve.

Three leg classes have a closed form (issue #10): a length between two joint centres
(U/R - P - R/U/S legs: UPS, UPU, RPU), a planar RR pair (the 4-RRR leg of docs/reference-machines.md), and a
slider on a rail carrying a fixed-length link (the PRS leg). Each builder returns a
:class:`~redkin.chains.chain.Chain` whose ``closed_form`` solves it; the general Newton of
:func:`~redkin.chains.ik.solve_leg_ik` solves the same chain and a test holds them equal.
Every solver returns a :class:`~redkin.chains.ik.LegIKSolution`: status converged where
forward kinematics of the result meets the frame to ``tol``, unreachable where it does not
(out of reach, or a pose off the leg's motion manifold), non_finite for NaN/inf input.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import validate
from ..core.frozen import restore
from ..core.rotations import cross
from ..errors import InputError
from .chain import Chain
from .ik import LegIKSolution, platform_frames, verified as _verified
from .joints import Prismatic, Revolute, Spherical, Universal
from .parallelogram_forms import recognise_arm_parallelogram
from .se3 import rodrigues
from .solve import CONVERGED, NON_FINITE, RANK_RTOL, SINGULAR, UNREACHABLE
from .subproblems import rotate_onto, rotate_onto_two, rotation_angles


def _platform_point(R, r, A):
    """a = r + R A (..., 3) [m] of the platform-frame point A (3,)."""
    return r + np.einsum("...ij,j->...i", R, A)


def _platform_vector_T(R, A):
    """R A (3, N) for pose-last rotations R (3, 3, N) and one platform-frame point A (3,)."""
    return R[:, 0] * A[0] + R[:, 1] * A[1] + R[:, 2] * A[2]


def _row_T(d, RA, J_r, J_w):
    """d^T (J_r - [R A x] J_w) (n, N) = d^T J_r - (d x R A)^T J_w, pose-last: the rate of the platform
    point R A along d (3, N) per unit p'; J_r, J_w (3, n, N)."""
    dxa = cross(d, RA, axis=0)
    return np.sum(d[:, None] * J_r - dxa[:, None] * J_w, axis=0)


def _actuator_status(closed, finite_in, singular):
    """Per-pose status (N,) int8 of a closed-form actuator row: converged, singular (no force on the
    platform), unreachable (the leg does not close on the pose) or non_finite (NaN/inf input)."""
    status = np.where(closed, np.where(singular, SINGULAR, CONVERGED), np.where(finite_in, UNREACHABLE, NON_FINITE))
    return status.astype(np.int8)


def _joint_group(letter: str, point, axes, where: str):
    if letter == "R":
        if len(axes) != 1:
            raise InputError(f"{where}: a revolute joint has 1 axis, got {len(axes)}")
        return Revolute(point, axes[0])
    if letter == "U":
        return Universal(point, axes)
    if letter == "S":
        return Spherical(point, axes) if axes else Spherical(point)
    raise InputError(f"{where}: joint: expected 'R', 'U' or 'S', got {letter!r}")


# ---------------------------------------------------------------- length between two joint centres


@dataclass(frozen=True, eq=False)
class DistanceIK:
    """Closed form of a base group (R or U at B) - P along B A - platform group (R, U or S at A).

    q = |r + R A - B| (Eqs. 7-9); the base group turns the reference leg direction d0 onto
    w = (a - B) / q (subproblem 1 for R, 2 for U, the branch nearest the reference); the
    platform group takes the remaining rotation Rb^T R M_R^T (:func:`rotation_angles`).
    """

    base_point: np.ndarray
    platform_point: np.ndarray  # platform frame
    base_axes: np.ndarray  # (jb, 3)
    platform_axes: np.ndarray  # (ja, 3)
    direction: np.ndarray  # d0, reference leg direction
    length: float  # L0, reference length

    def solve(self, chain: Chain, R, r, tol: float = 1e-13) -> LegIKSolution:
        R, r, _ = platform_frames(R, r)
        c = _platform_point(R, r, self.platform_point) - self.base_point
        q = np.linalg.norm(c, axis=-1)
        with np.errstate(invalid="ignore", divide="ignore"):
            w = c / q[..., None]
        if len(self.base_axes) == 1:
            base = rotate_onto(self.base_axes[0], self.direction, w)[..., None]
            Rb = rodrigues(self.base_axes[0], base[..., 0])
        else:
            candidates = [rotate_onto_two(*self.base_axes, self.direction, w, b) for b in (1.0, -1.0)]
            t = [np.stack(pair, axis=-1) for pair in candidates]
            size = [np.max(np.abs(x), axis=-1) for x in t]
            base = np.where(((size[1] < size[0]) | np.isnan(size[0]))[..., None], t[1], t[0])
            Rb = rodrigues(self.base_axes[0], base[..., 0]) @ rodrigues(self.base_axes[1], base[..., 1])
        rest = np.swapaxes(Rb, -1, -2) @ R @ chain.home_R.T
        theta = np.concatenate((base, (q - self.length)[..., None], rotation_angles(self.platform_axes, rest)), axis=-1)
        return _verified(chain, theta, R, r, tol)

    def actuates(self, chain: Chain) -> bool:
        """True when :meth:`actuation_T` holds for the chain: its prismatic joint is the actuator."""
        return chain.actuated == len(self.base_axes)

    def actuation_T(self, chain: Chain, r, R, J_r, J_w, tol: float = 1e-12):
        """Actuator value, J_b row and status of the leg, pose-last, in closed form (Eq. 14).

        r (3, N) [m], R (3, 3, N), J_r, J_w (3, n, N) of the platform motion ->
        q (N,) [m] = home value + |c| - L0 with c = r + R A - B; row (n, N) = w^T (J_r - [R A x] J_w),
        w = c / |c|: the force along the leg through both joint centres is reciprocal to every
        passive joint (R or U at B, U or S at A), not to the slider. status (N,) into :data:`STATUS`:
        singular where |c| = 0; for a leg with fewer than 6 coordinates (RPU, UPU) unreachable where
        it does not close on the pose (verified by :meth:`solve`; a U-P-S leg closes wherever |c| > 0).
        """
        RA = _platform_vector_T(R, self.platform_point)
        c = r + RA - self.base_point[:, None]
        q = np.sqrt(np.sum(c * c, axis=0))
        finite = np.isfinite(q)
        closed = finite
        if chain.n_coords < 6:
            ik = self.solve(chain, np.moveaxis(R, -1, 0), np.moveaxis(r, -1, 0), tol=tol)
            closed = finite & ik.success
        singular = closed & ~(q > 0)
        with np.errstate(invalid="ignore", divide="ignore"):
            row = _row_T(c / q, RA, J_r, J_w)
        row[:, singular | ~closed] = np.nan
        value = np.where(closed, chain.home_values[chain.actuated] + q - self.length, np.nan)
        return value, row, _actuator_status(closed, finite, singular)


def distance_leg(
    name: str,
    base_joint: str,
    base_point,
    base_axes,
    platform_joint: str,
    platform_point,
    platform_axes,
    home_R=np.eye(3),
    home_r=(0.0, 0.0, 0.0),
    actuated: bool = True,
) -> Chain:
    """A leg X-P-Y between the joint centres B (base) and A (platform), e.g. UPS, UPU, RPU.

    base_point : (3,) [m] B; platform_point : (3,) [m] A in the platform frame.
    base_axes, platform_axes : axes of the two joints in the base frame at the reference
        configuration (the platform at (home_R, home_r)); S defaults to X, Y, Z.
    The prismatic joint runs along B A0 (A0 = home_r + home_R A); its value is the length q [m].
    """
    where = f"leg {name!r}"
    B = validate.vector3(base_point, f"{where}: base point")
    A = validate.vector3(platform_point, f"{where}: platform point")
    home_R, home_r = np.asarray(home_R, float), validate.vector3(home_r, f"{where}: home position")
    A0 = home_r + home_R @ A
    L0 = float(np.linalg.norm(A0 - B))
    if L0 == 0.0:
        raise InputError(f"{where}: the joint centres coincide at the reference configuration")
    if base_joint not in ("R", "U"):
        raise InputError(f"{where}: base joint: expected 'R' or 'U' for a closed form, got {base_joint!r}")
    d0 = (A0 - B) / L0
    first = _joint_group(base_joint, B, tuple(base_axes), f"{where}: base joint")
    last = _joint_group(platform_joint, A0, tuple(platform_axes), f"{where}: platform joint")
    jb, ja = first.n_coords, last.n_coords
    home_values = np.zeros(jb + 1 + ja)
    home_values[jb] = L0
    axes_b = np.array([p.axis for p in first.primitives])
    axes_a = np.array([p.axis for p in last.primitives])
    solver = DistanceIK(B, A, axes_b, axes_a, d0, L0)
    return Chain(
        (first, Prismatic(d0), last), home_R, home_r, name=name,
        actuated=jb if actuated else None, home_values=home_values, closed_form=solver,
    )


# ---------------------------------------------------------------- planar RR pair


@dataclass(frozen=True, eq=False)
class PlanarRRIK:
    """Closed form of R(B) - link l1 - R(elbow) - link l2 - R(A) with axes along base Z.

    With c = r + R A - B and d = |c|: theta_1 = atan2(c_y, c_x) + mode acos((l1^2 + d^2 - l2^2) / (2 l1 d))
    (docs/reference-machines.md, 4-RRR; mode +1: the elbow counter-clockwise of the line B -> A); the elbow
    angle from the distal link's direction; the last joint takes the rest of the rotation about Z.
    """

    base_point: np.ndarray
    platform_point: np.ndarray
    l1: float
    l2: float
    mode: float
    reference_angles: np.ndarray  # (3,) the joint values at the reference configuration

    #: The working modes by name (mode +1 / -1), as a model file's leg ``mode`` names them.
    BRANCHES = {1.0: "elbow counter-clockwise", -1.0: "elbow clockwise"}

    @property
    def branch(self) -> str:
        """The name of the working mode this closed form stays on."""
        return self.BRANCHES[self.mode]

    def solve(self, chain: Chain, R, r, tol: float = 1e-13) -> LegIKSolution:
        R, r, _ = platform_frames(R, r)
        a = _platform_point(R, r, self.platform_point)
        c = a - self.base_point
        d = np.hypot(c[..., 0], c[..., 1])
        with np.errstate(invalid="ignore", divide="ignore"):
            cos_in = (self.l1**2 + d * d - self.l2**2) / (2.0 * self.l1 * d)
            proximal = np.arctan2(c[..., 1], c[..., 0]) + self.mode * np.arccos(np.where(np.abs(cos_in) <= 1, cos_in, np.nan))
        elbow = self.base_point[:2] + self.l1 * np.stack((np.cos(proximal), np.sin(proximal)), axis=-1)
        distal = np.arctan2(a[..., 1] - elbow[..., 1], a[..., 0] - elbow[..., 0])
        Rrel = R @ chain.home_R.T
        phi = np.arctan2(Rrel[..., 1, 0], Rrel[..., 0, 0])
        values = np.stack((proximal, distal - proximal, phi + self.reference_angles.sum() - distal), axis=-1)
        theta = _wrap(values - self.reference_angles)
        return _verified(chain, theta, R, r, tol)


    def actuates(self, chain: Chain) -> bool:
        """True when :meth:`actuation_T` holds for the chain: its base revolute is the actuator."""
        return chain.actuated == 0

    def proximal_T(self, R, r):
        """theta_1 (N,) [rad], the base joint's coordinate (its value minus the reference) as
        :meth:`solve` computes it, and c = r + R A - B (3, N), pose-last; NaN out of the links' reach."""
        c = r + _platform_vector_T(R, self.platform_point) - self.base_point[:, None]
        d = np.hypot(c[0], c[1])
        with np.errstate(invalid="ignore", divide="ignore"):
            cos_in = (self.l1**2 + d * d - self.l2**2) / (2.0 * self.l1 * d)
            proximal = np.arctan2(c[1], c[0]) + self.mode * np.arccos(np.where(np.abs(cos_in) <= 1, cos_in, np.nan))
        return _wrap(proximal - self.reference_angles[0]), c

    def actuator_row_T(self, chain: Chain, theta_1, r, R, J_r, J_w) -> np.ndarray:
        """J_b row (n, N) of the leg actuated at its base revolute: the base joint turns the elbow
        E = B + Rz(theta_1) (E_0 - B), E' = theta_1' z x (E - B); the distal link d = P - E (P = r + R A)
        keeps its length, d . (P' - E') = 0, so theta_1' = (d^T J_r + (R A x d)^T J_w) p' / (d . (z x (E - B))).
        theta_1 (N,) [rad]; r (3, N), R (3, 3, N), J_r, J_w (3, n, N). NaN where d . (z x (E - B)) = 0 (the
        elbow stretched or folded: the actuator cannot move the platform). Equal to the Joshi-Tsai row (tested)."""
        base, elbow = [j for j in chain.joints if j.n_coords][:2]  # a rigid link (no coordinate) is no joint here
        B, E0, z = self.base_point, elbow.point, base.axis
        c, s = np.cos(theta_1), np.sin(theta_1)
        e0 = E0 - B
        ze0 = np.cross(z, e0)
        e = c * e0[:, None] + s * ze0[:, None] + (1.0 - c) * float(z @ e0) * z[:, None]  # Rodrigues, (3, N)
        RA = np.tensordot(self.platform_point, R, axes=(0, 1))  # (3, N)
        d = r + RA - B[:, None] - e
        power = np.sum(d * cross(z[:, None], e, axis=0), axis=0)
        row = np.einsum("kn,kjn->jn", d, J_r) + np.einsum("kn,kjn->jn", cross(RA, d, axis=0), J_w)
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(np.abs(power) > 1e-12 * self.l1 * self.l2, row / power, np.nan)

    def actuation_T(self, chain: Chain, r, R, J_r, J_w, tol: float = 1e-12):
        """Actuator value (N,) [rad], J_b row (n, N) and status (N,) of the leg, pose-last, in closed
        form (:meth:`proximal_T`, :meth:`actuator_row_T`), without the other joints' values: unreachable
        where the links do not reach the platform point or the platform leaves the leg's plane (its
        point off the base joint's plane by more than ``tol`` [m], its z axis tilted), singular where the
        row is NaN."""
        theta_1, c = self.proximal_T(R, r)
        finite = np.isfinite(c).all(axis=0) & np.isfinite(R).all(axis=(0, 1))
        closed = finite & np.isfinite(theta_1) & (np.abs(c[2]) <= tol) & (np.abs(R[2, 2] - 1.0) <= tol)
        row = self.actuator_row_T(chain, np.where(closed, theta_1, 0.0), r, R, J_r, J_w)
        singular = closed & ~np.isfinite(row).all(axis=0)
        row[:, ~closed] = np.nan
        value = np.where(closed, chain.home_values[0] + theta_1, np.nan)
        return value, row, _actuator_status(closed, finite, singular)


def _wrap(angle):
    """Angle(s) wrapped to (-pi, pi]."""
    return -np.remainder(np.pi - angle, 2.0 * np.pi) + np.pi


def planar_rr_leg(name: str, base_point, l1: float, l2: float, platform_point, home_R=np.eye(3), home_r=(0.0, 0.0, 0.0), mode: float = 1.0) -> Chain:
    """The 4-RRR leg of docs/reference-machines.md: actuated R at B (axis Z), passive elbow, passive R at A.

    Joint values: the proximal link's angle from the base X axis [rad], the elbow angle
    (distal minus proximal direction) [rad], the platform joint's angle (platform rotation
    minus distal direction) [rad]. mode : +1 / -1 working mode (elbow counter-clockwise / clockwise).
    """
    where = f"leg {name!r}"
    B = validate.vector3(base_point, f"{where}: base point")
    A = validate.vector3(platform_point, f"{where}: platform point")
    home_R, home_r = np.asarray(home_R, float), validate.vector3(home_r, f"{where}: home position")
    if not (l1 > 0 and l2 > 0):
        raise InputError(f"{where}: link lengths: expected l1, l2 > 0 m, got {l1!r}, {l2!r}")
    if mode not in (1, -1):
        raise InputError(f"{where}: mode: expected +1 or -1, got {mode!r}")
    a0 = home_r + home_R @ A
    c = a0 - B
    d = float(np.hypot(c[0], c[1]))
    cos_in = (l1**2 + d * d - l2**2) / (2 * l1 * d) if d > 0 else np.inf
    if abs(c[2]) > 1e-12 or not abs(cos_in) <= 1:
        raise InputError(f"{where}: mode: no solution at the reference configuration (platform point out of the links' reach or off the plane)")
    t1 = float(np.arctan2(c[1], c[0]) + mode * np.arccos(cos_in))
    E0 = B + l1 * np.array([np.cos(t1), np.sin(t1), 0.0])
    t12 = float(np.arctan2(a0[1] - E0[1], a0[0] - E0[0]))
    phi0 = float(np.arctan2(home_R[1, 0], home_R[0, 0]))
    z = (0.0, 0.0, 1.0)
    reference = _wrap(np.array([t1, t12 - t1, phi0 - t12]))
    return Chain(
        (Revolute(B, z), Revolute(E0, z), Revolute(a0, z)), home_R, home_r, name=name, actuated=0,
        home_values=reference, closed_form=PlanarRRIK(B, A, float(l1), float(l2), float(mode), reference),
    )


# ---------------------------------------------------------------- slider on a rail with a fixed-length link


@dataclass(frozen=True, eq=False)
class RailLinkIK:
    """Closed form of P (rail through B along e) - R (hinge axis t on the slider) - link L - S (at A).

    With c = r + R A - B, h = c . e, u = c - h e: the slider height s = h + mode sqrt(L^2 - |u|^2)
    (mode -1: the slider below the spherical joint); the hinge angle turns the reference link
    direction onto the current one; the spherical joint takes the remaining rotation.
    The leg is closed only where u . t = 0 (the S centre in the hinge plane): its constraint.
    """

    base_point: np.ndarray
    rail: np.ndarray
    hinge: np.ndarray
    platform_point: np.ndarray
    length: float
    mode: float
    link0: np.ndarray  # reference link direction (unit)
    spherical_axes: np.ndarray
    slider0: float  # the slider's position along the rail from B at the reference configuration [m]

    #: The working modes by name (mode -1 / +1: the slider below / above the spherical joint along the rail).
    BRANCHES = {-1.0: "slider below", 1.0: "slider above"}

    @property
    def branch(self) -> str:
        """The name of the working mode this closed form stays on."""
        return self.BRANCHES[self.mode]

    def solve(self, chain: Chain, R, r, tol: float = 1e-13) -> LegIKSolution:
        R, r, _ = platform_frames(R, r)
        c = _platform_point(R, r, self.platform_point) - self.base_point
        h = np.sum(c * self.rail, axis=-1)
        u = c - h[..., None] * self.rail
        with np.errstate(invalid="ignore"):
            s = h + self.mode * np.sqrt(self.length**2 - np.sum(u * u, axis=-1))
        link = (c - s[..., None] * self.rail) / self.length
        hinge = rotate_onto(self.hinge, self.link0, link)
        rest = np.swapaxes(rodrigues(self.hinge, hinge), -1, -2) @ R @ chain.home_R.T
        theta = np.concatenate(((s - self.slider0)[..., None], hinge[..., None], rotation_angles(self.spherical_axes, rest)), axis=-1)
        return _verified(chain, theta, R, r, tol)

    def pose_constraints(self, r, R, J_r6, J_w6):
        """The leg's constraint on the platform with its joints eliminated: the spherical centre
        in the hinge plane, g = t . (r + R A - B) = 0 [m].

        r (..., 3), R (..., 3, 3), J_r6, J_w6 (..., 3, 6) of the pose description ->
        g (..., 1), dg/dx (..., 1, 6) = t^T (J_r6 - [R A x] J_w6).
        """
        RA = np.einsum("...ij,j->...i", R, self.platform_point)
        g = np.sum((r + RA - self.base_point) * self.hinge, axis=-1)
        # t^T (omega x RA) = omega . (RA x t)
        dg = np.einsum("i,...ij->...j", self.hinge, J_r6) + np.einsum("...i,...ij->...j", np.cross(RA, self.hinge), J_w6)
        return g[..., None], dg[..., None, :]

    #: rows of :meth:`pose_constraints` (the hinge-plane condition)
    n_pose_constraints = 1

    def reaches_T(self, r, R):
        """(N,) bool: the link reaches the rail, |u| <= L (pose-last r (3, N), R (3, 3, N)); with the
        hinge-plane constraint met, the leg then closes (the spherical joint takes any rotation)."""
        c = r + _platform_vector_T(R, self.platform_point) - self.base_point[:, None]
        h = np.sum(c * self.rail[:, None], axis=0)
        u = c - h * self.rail[:, None]
        return np.sum(u * u, axis=0) <= self.length**2

    def actuates(self, chain: Chain) -> bool:
        """True when :meth:`actuation_T` holds for the chain: the slider (coordinate 0) is the actuator."""
        return chain.actuated == 0

    def actuation_T(self, chain: Chain, r, R, J_r, J_w, tol: float = 1e-12):
        """Slider value, J_b row and status of the leg, pose-last, in closed form.

        r (3, N) [m], R (3, 3, N), J_r, J_w (3, n, N) of the platform motion. With c = r + R A - B,
        h = c . e, u = c - h e: s = h + mode sqrt(L^2 - |u|^2) and the link l = c - s e. The
        actuation wrench is the force along the link through the spherical centre (reciprocal to
        the hinge and the spherical joint, not to the slider), so s' = l^T (J_r - [R A x] J_w) p' / (l . e).
        -> s (N,) [m] (home value + s - s0), row (n, N), status (N,) into :data:`STATUS`: unreachable
        where the leg does not close on the pose (|t . c| > tol [m], or |u| > L), singular where the
        link is normal to the rail (|l . e| <= RANK_RTOL L: the slider cannot push the platform).
        """
        RA = _platform_vector_T(R, self.platform_point)
        c = r + RA - self.base_point[:, None]
        e = self.rail
        h = e[0] * c[0] + e[1] * c[1] + e[2] * c[2]
        u = c - h * e[:, None]
        rho2 = self.length**2 - np.sum(u * u, axis=0)
        off_plane = np.abs(np.sum(c * self.hinge[:, None], axis=0))
        finite = np.isfinite(c).all(axis=0) & np.isfinite(R).all(axis=(0, 1))  # the input's (a far pose is unreachable)
        closed = finite & (rho2 >= 0) & (off_plane <= tol)
        with np.errstate(invalid="ignore"):
            s = h + self.mode * np.sqrt(np.where(closed, rho2, np.nan))
        link = c - s * e[:, None]
        power = np.sum(link * e[:, None], axis=0)
        singular = closed & ~(np.abs(power) > RANK_RTOL * self.length)
        with np.errstate(invalid="ignore", divide="ignore"):
            row = _row_T(link, RA, J_r, J_w) / power
        row[:, singular] = np.nan
        value = chain.home_values[0] + s - self.slider0
        return value, row, _actuator_status(closed, finite, singular)


@dataclass(frozen=True, eq=False)
class RailLinkStack:
    """The hinge-plane constraints of several rail-link legs evaluated together, pose-last.

    base, hinge, platform : (L, 3) B_l, t_l, A_l (platform frame) of the legs' :class:`RailLinkIK`;
    rail (L, 3), length (L,). Arrays (L, ., N), products written out (no BLAS threads): the accelerator of the
    per-leg :meth:`RailLinkIK.pose_constraints` pose-last (the same formulas, stacked over legs).
    """

    base: np.ndarray
    hinge: np.ndarray
    platform: np.ndarray
    rail: np.ndarray
    length: np.ndarray

    @classmethod
    def of(cls, solvers) -> "RailLinkStack":
        return cls(*(np.array([getattr(s, f) for s in solvers], float) for f in ("base_point", "hinge", "platform_point", "rail", "length")))

    def pose_constraints_T(self, r, R, J_r6, J_w6):
        """G (L, N) [m] = t_l . (r + R A_l - B_l) and dG/dx (L, 6, N) = t_l^T J_r6 + (R A_l x t_l)^T J_w6."""
        RA = self._rotated(R)
        t = self.hinge[:, :, None]
        G = np.sum(t * (RA + r[None]), axis=1) - np.sum(self.hinge * self.base, axis=1)[:, None]
        W = cross(RA, t, axis=1)
        h = self.hinge[:, :, None, None]
        dG = h[:, 0] * J_r6[0][None] + h[:, 1] * J_r6[1][None] + h[:, 2] * J_r6[2][None] + W[:, 0, None] * J_w6[0][None]
        dG += W[:, 1, None] * J_w6[1][None]
        dG += W[:, 2, None] * J_w6[2][None]
        return G, dG

    def _rotated(self, R):
        """R A_l (L, 3, N) for R (3, 3, N)."""
        A = self.platform[:, :, None, None]
        return A[:, 0] * R[None, :, 0] + A[:, 1] * R[None, :, 1] + A[:, 2] * R[None, :, 2]

    def reaches_T(self, r, R):
        """(N,) bool: every link reaches its rail (see :meth:`RailLinkIK.reaches_T`)."""
        c = self._rotated(R) + (r[None] - self.base[:, :, None])
        h = np.sum(c * self.rail[:, :, None], axis=1)
        u = c - h[:, None] * self.rail[:, :, None]
        return np.all(np.sum(u * u, axis=1) <= (self.length**2)[:, None], axis=0)


def rail_link_leg(name: str, base_point, rail, hinge, length: float, platform_point, home_R=np.eye(3), home_r=(0.0, 0.0, 0.0), mode: float = -1.0, actuated: bool = True) -> Chain:
    """The PRS leg of docs/reference-machines.md: actuated slider on a rail through B along ``rail``, a hinge with
    axis ``hinge`` (normal to the rail) on the slider, a link of ``length`` [m] to a spherical joint
    at the platform point A (platform frame). mode -1: slider below the spherical joint.

    Joint values: the slider's position s along the rail from B [m], the hinge angle from the
    reference [rad], the spherical joint's three angles about X, Y, Z [rad].
    """
    where = f"leg {name!r}"
    B = validate.vector3(base_point, f"{where}: base point")
    e = validate.direction(rail, f"{where}: rail")
    t = validate.direction(hinge, f"{where}: hinge axis")
    A = validate.vector3(platform_point, f"{where}: platform point")
    home_R, home_r = np.asarray(home_R, float), validate.vector3(home_r, f"{where}: home position")
    if abs(np.dot(e, t)) > 1e-9:
        raise InputError(f"{where}: hinge axis: expected normal to the rail, got rail . hinge = {np.dot(e, t):.3g}")
    if not length > 0:
        raise InputError(f"{where}: link length: expected > 0 m, got {length!r}")
    if mode not in (1, -1):
        raise InputError(f"{where}: mode: expected +1 (slider above) or -1 (slider below), got {mode!r}")
    c = home_r + home_R @ A - B
    h = float(c @ e)
    u = c - h * e
    if abs(u @ t) > 1e-12 or not u @ u <= length**2:
        raise InputError(f"{where}: mode: no solution at the reference configuration (spherical joint out of the link's reach or off the hinge plane)")
    s0 = h + mode * np.sqrt(length**2 - u @ u)
    slider = B + s0 * e
    a0 = B + c
    S = Spherical(a0)
    return Chain(
        (Prismatic(e), Revolute(slider, t), S), home_R, home_r, name=name, actuated=0 if actuated else None,
        home_values=(s0, 0.0, 0.0, 0.0, 0.0),
        closed_form=RailLinkIK(B, e, t, A, float(length), float(mode), (a0 - slider) / length, np.array(S.axes), float(s0)),
    )


# ---------------------------------------------------------------- recognising the leg classes


def _parallel(a, b, tol=1e-9) -> bool:
    return bool(np.linalg.norm(cross(a, b)) <= tol * max(np.linalg.norm(a) * np.linalg.norm(b), 1e-300))


def _along_z(axis, rtol: float, atol: float) -> bool:
    """np.allclose(axis, (0, 0, 1), rtol, atol) of a 3-vector, in scalars (|a - b| <= atol + rtol |b|, NaN never):
    the recognisers run on every build and on every chain design (design.chain_form)."""
    return all(abs(float(a) - b) <= atol + rtol * abs(b) for a, b in zip(axis, (0.0, 0.0, 1.0)))


def _recognise_distance(chain, joints, A_of):
    if len(joints) != 3 or joints[0].letter not in "RU" or joints[1].letter != "P" or joints[2].letter not in "RUS":
        return None
    first, slide, last = joints
    B, A0, d = first.point, last.point, slide.direction
    L0 = float(np.linalg.norm(A0 - B))
    if L0 == 0.0 or not _parallel(d, A0 - B) or np.dot(d, A0 - B) <= 0:
        return None
    axes = lambda j: np.array([p.axis for p in j.primitives])  # noqa: E731
    return DistanceIK(B, A_of(A0), axes(first), axes(last), d, L0)


def _recognise_rail_link(chain, joints, A_of):
    if [j.letter for j in joints] != ["P", "R", "S"]:
        return None
    slide, hinge, sphere = joints
    e, t, S0, A0 = slide.direction, hinge.axis, hinge.point, sphere.point
    link = A0 - S0
    L = float(np.linalg.norm(link))
    if L == 0.0 or abs(np.dot(e, t)) > 1e-9 or abs(np.dot(link, t)) > 1e-9 * L:
        return None
    mode = -1.0 if np.dot(link, e) > 0 else 1.0
    return RailLinkIK(S0, e, t, A_of(A0), L, mode, link / L, np.array(sphere.axes), 0.0)


def _recognise_planar_rr(chain, joints, A_of):
    if [j.letter for j in joints] != ["R", "R", "R"] or not all(_along_z(j.axis, 1e-5, 1e-12) for j in joints):
        return None
    B, E0, a0 = (j.point for j in joints)
    l1, l2 = float(np.hypot(*(E0 - B)[:2])), float(np.hypot(*(a0 - E0)[:2]))
    if l1 == 0.0 or l2 == 0.0:
        return None
    c, e = (a0 - B)[:2], (E0 - B)[:2]
    side = c[0] * e[1] - c[1] * e[0]
    if side == 0.0:
        return None
    t1 = np.arctan2(e[1], e[0])
    t12 = np.arctan2(*(a0 - E0)[1::-1])
    phi0 = np.arctan2(chain.home_R[1, 0], chain.home_R[0, 0])
    reference = _wrap(np.array([t1, t12 - t1, phi0 - t12]))
    return PlanarRRIK(B, A_of(a0), l1, l2, 1.0 if side > 0 else -1.0, reference)


# ---------------------------------------------------------------- an R-R arm carrying the platform

#: |omega_x|, |omega_y|, |v_z| of a screw axis (an arm's axes off Z) below this count as zero (a planar twist).
PLANAR_TOL = 1e-12


@dataclass(frozen=True, eq=False)
class PlanarArmIK:
    """Closed form of R(B) - link l1 - R(A) with axes along base Z, the platform fixed to the distal link
    (the x-y machine's arm 1: A the elbow, a point of the platform).

    With c = r + R A - B: theta_1 = atan2(c_y, c_x) (minus its reference value), closed where |c| = l1 and
    the pose is planar; the elbow takes the rest of the platform's turn about Z.
    """

    base_point: np.ndarray
    platform_point: np.ndarray  # the elbow A, platform frame
    l1: float
    reference: float  # atan2 of E_0 - B [rad]: the base joint's angle at the reference configuration

    def solve(self, chain: Chain, R, r, tol: float = 1e-13):
        """The arm's coordinates theta (..., 2) [rad] at platform frames R (..., 3, 3), r (..., 3) [m]
        (a :class:`~redkin.chains.ik.LegIKSolution`, verified by forward kinematics to ``tol``)."""
        R, r, _ = platform_frames(R, r)
        c = r + np.einsum("...ij,j->...i", R, self.platform_point) - self.base_point
        Rrel = R @ chain.home_R.T
        theta_1 = _wrap(np.arctan2(c[..., 1], c[..., 0]) - self.reference)
        turn = np.arctan2(Rrel[..., 1, 0], Rrel[..., 0, 0])
        return _verified(chain, np.stack((theta_1, _wrap(turn - theta_1)), axis=-1), R, r, tol)

    def actuates(self, chain: Chain) -> bool:
        """True when :meth:`actuation_T` holds for the chain: its base revolute is the actuator."""
        return chain.actuated == 0

    def actuation_T(self, chain: Chain, r, R, J_r, J_w, tol: float = 1e-12):
        """Actuator value (N,) [rad], J_b row (n, N) and status (N,) of the arm, pose-last, in closed form.

        r (3, N) [m], R (3, 3, N), J_r, J_w (3, n, N) of the platform motion. The base joint turns the
        link c = r + R A - B of fixed length about Z, so c' = theta_1' Z x c and theta_1' = (Z x c)^T
        (J_r - [R A x] J_w) p' / (c . c). Unreachable where the link's length is off l1 by more than
        ``tol`` [m] or the pose leaves the plane (c_z, the tilt of R's z axis, as PlanarRRIK.actuation_T).
        """
        RA = _platform_vector_T(R, self.platform_point)
        c = r + RA - self.base_point[:, None]
        finite = np.isfinite(c).all(axis=0) & np.isfinite(R).all(axis=(0, 1))
        length = np.sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2])
        closed = finite & (np.abs(length - self.l1) <= tol) & (np.abs(c[2]) <= tol) & (np.abs(R[2, 2] - 1.0) <= tol)
        theta_1 = _wrap(np.arctan2(c[1], c[0]) - self.reference)
        t0, t1 = -c[1], c[0]  # Z x c (its z entry 0)
        m0, m1, m2 = -RA[2] * t1, RA[2] * t0, RA[0] * t1 - RA[1] * t0  # R A x (Z x c)
        with np.errstate(invalid="ignore", divide="ignore"):
            row = (t0 * J_r[0] + t1 * J_r[1] + (m0 * J_w[0] + m1 * J_w[1] + m2 * J_w[2])) / (c[0] * c[0] + c[1] * c[1])
        row[:, ~closed] = np.nan
        value = np.where(closed, chain.home_values[0] + theta_1, np.nan)
        return value, row, _actuator_status(closed, finite, np.zeros_like(closed))


def _recognise_planar_arm(chain, joints, A_of):
    """A :class:`PlanarArmIK` for a chain of two revolutes about base Z (an arm ending in the platform), else None."""
    if [j.letter for j in joints] != ["R", "R"] or not all(_along_z(j.axis, 0.0, PLANAR_TOL) for j in joints):
        return None
    B, E0 = joints[0].point, joints[1].point
    l1 = float(np.hypot(*(E0 - B)[:2]))
    if l1 == 0.0 or abs(E0[2] - B[2]) > PLANAR_TOL:
        return None
    return PlanarArmIK(B, A_of(E0), l1, float(np.arctan2(E0[1] - B[1], E0[0] - B[0])))


#: Closed-form accelerators, tried in order on a chain written joint by joint.
RECOGNISERS = (_recognise_distance, _recognise_rail_link, _recognise_planar_rr, recognise_arm_parallelogram, _recognise_planar_arm)


def with_closed_form(chain: Chain) -> Chain:
    """The chain with a closed-form IK attached when its joints form one of the leg classes
    (X-P-Y along the line of the joint centres, P-R-S with the link normal to the hinge, planar RRR
    about base Z, an R-R-Pa-R or P-R-Pa-R arm with a parallelogram forearm) or an R-R arm about base Z carrying the
    platform (:class:`PlanarArmIK`); otherwise the chain unchanged (the general Newton then solves it).
    The working mode is read off the reference configuration.
    """
    if chain.closed_form is not None:
        return chain
    joints = [j for j in chain.joints if j.n_coords]
    A_of = lambda a0: chain.home_R.T @ (np.asarray(a0) - chain.home_r)  # noqa: E731  platform-frame point
    for recognise in RECOGNISERS:
        solver = recognise(chain, joints, A_of)
        if solver is not None:  # the chain as it was checked and built, with its solver (not built again)
            return restore(Chain, {**chain.__dict__, "closed_form": solver})
    return chain
