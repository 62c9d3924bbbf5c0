"""Pose parameterisations: p (..., n) -> r, R, J_r, J_w.

A parameterisation maps the generalised coordinates p of the moving platform
to its position r (..., 3) [m] and orientation R (..., 3, 3) in the base
frame, and gives the analytic Jacobians

    r' = J_r p'   (..., 3, n)        omega = J_w p'   (..., 3, n)

with omega the platform's angular velocity in the base frame. Every
Jacobian of redkin uses the velocity order of p.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import ClassVar

import numpy as np

from .. import validate
from ..core.rotations import matrix_T
from ..chains import planar as planar_forms
from ..chains.motion import DerivedMotion, PoseDescription, XYZRxRyRz
from ..errors import InputError


@dataclass(frozen=True)
class PoseParameterisation:
    """Interface; subclasses name their coordinates and implement :meth:`frames_T`."""

    name: ClassVar[str]
    coordinates: ClassVar[tuple[str, ...]]
    units: ClassVar[tuple[str, ...]]  # "m" or "rad" per coordinate
    #: Entries of J_r and J_w that are zero at every pose, (3, n) bool each, or None.
    #: Kernels skip them: a structural fact of the parameterisation, not a tolerance.
    structural_zeros: ClassVar[tuple[np.ndarray, np.ndarray] | None] = None

    @property
    def n(self) -> int:
        """Number of generalised coordinates."""
        return len(self.coordinates)

    def frames_T(self, p: np.ndarray):
        """Pose-last kernel: p (n, N) -> r (3, N), R (3, 3, N), J_r (3, n, N), J_w (3, n, N)."""
        raise NotImplementedError

    def frames(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(r (..., 3), R (..., 3, 3), J_r (..., 3, n), J_w (..., 3, n))`` at p (..., n).

        InputError (naming ``pose``) unless p is finite numbers of shape (..., n).
        """
        p = validate.poses(p, self)
        batch = p.shape[:-1]
        r, R, J_r, J_w = self.frames_T(p.reshape(-1, self.n).T)
        return (
            r.T.reshape(batch + (3,)),
            np.moveaxis(R, -1, 0).reshape(batch + (3, 3)),
            np.moveaxis(J_r, -1, 0).reshape(batch + (3, self.n)),
            np.moveaxis(J_w, -1, 0).reshape(batch + (3, self.n)),
        )

    def position(self, p: np.ndarray) -> np.ndarray:
        """r (..., 3) [m]."""
        return self.frames(p)[0]

    def rotation(self, p: np.ndarray) -> np.ndarray:
        """R (..., 3, 3)."""
        return self.frames(p)[1]

    def describe(self) -> str:
        return ", ".join(f"{c} [{u}]" for c, u in zip(self.coordinates, self.units))


@dataclass(frozen=True)
class ZBetaGamma(PoseParameterisation):
    """The paper's 3-DOF pose p = (z, beta, gamma), Sec. 2.2.

    r = Rot(X, beta) Tran(w, z) = z (0, -sin beta, cos beta)      Eq. (5)
    R = Rot(X, beta) Rot(v, gamma) = Rx(beta) Ry(gamma)           Eq. (6)
    J_r, J_w                                                      Eqs. (10), (12)
    """

    name: ClassVar[str] = "z-beta-gamma"
    coordinates: ClassVar[tuple[str, ...]] = ("z", "beta", "gamma")
    units: ClassVar[tuple[str, ...]] = ("m", "rad", "rad")
    structural_zeros: ClassVar = (
        np.array([[1, 1, 1], [0, 0, 1], [0, 0, 1]], bool),  # J_r, Eq. (10)
        np.array([[1, 0, 1], [1, 1, 0], [1, 1, 0]], bool),  # J_w, Eq. (12)
    )

    def frames_T(self, p):
        z, beta, gamma = p
        N = z.shape[0]
        cb, sb, cg, sg = np.cos(beta), np.sin(beta), np.cos(gamma), np.sin(gamma)
        zc, zs = z * cb, z * sb
        r = np.empty((3, N))
        r[0], r[1], r[2] = 0.0, -zs, zc  # Eq. (5)
        R = matrix_T([[cg, 0.0, sg], [sb * sg, cb, -sb * cg], [-cb * sg, sb, cb * cg]], N)  # Eq. (6)
        J_r = np.zeros((3, 3, N))  # Eq. (10)
        J_r[1, 0], J_r[1, 1], J_r[2, 0], J_r[2, 1] = -sb, -zc, cb, -zs
        # Eq. (12): omega = beta' X + gamma' v with v = Rx(beta) e_y = (0, cos beta, sin beta)
        J_w = np.zeros((3, 3, N))
        J_w[0, 1], J_w[1, 2], J_w[2, 2] = 1.0, cb, sb
        return r, R, J_r, J_w


@dataclass(frozen=True)
class XYZFixedAngles(PoseParameterisation):
    """General 6-DOF pose p = (x, y, z, phi, theta, psi).

    r = (x, y, z); R = Rz(psi) Ry(theta) Rx(phi) (rotations about the fixed
    base axes X, then Y, then Z), so omega = psi' Z + theta' Rz(psi) Y +
    phi' Rz(psi) Ry(theta) X.
    """

    name: ClassVar[str] = "xyz-fixed-angles"
    coordinates: ClassVar[tuple[str, ...]] = ("x", "y", "z", "phi", "theta", "psi")
    units: ClassVar[tuple[str, ...]] = ("m", "m", "m", "rad", "rad", "rad")

    def frames_T(self, p):
        N = p.shape[1]
        cf, sf = np.cos(p[3]), np.sin(p[3])
        ct, st = np.cos(p[4]), np.sin(p[4])
        cp, sp = np.cos(p[5]), np.sin(p[5])
        r = np.array(p[:3], dtype=float)
        R = matrix_T(
            [
                [cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf],
                [sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf],
                [-st, ct * sf, ct * cf],
            ],
            N,
        )
        J_r = np.zeros((3, 6, N))
        J_r[0, 0] = J_r[1, 1] = J_r[2, 2] = 1.0
        J_w = np.zeros((3, 6, N))
        J_w[:, 3] = (cp * ct, sp * ct, -st)  # Rz(psi) Ry(theta) X
        J_w[0, 4], J_w[1, 4] = -sp, cp  # Rz(psi) Y
        J_w[2, 5] = 1.0  # Z
        return r, R, J_r, J_w


@dataclass(frozen=True)
class XYPhi(PoseParameterisation):
    """Planar pose p = (x, y, phi): r = (x, y, 0), R = Rz(phi); omega = phi' Z."""

    name: ClassVar[str] = "x-y-phi"
    coordinates: ClassVar[tuple[str, ...]] = ("x", "y", "phi")
    units: ClassVar[tuple[str, ...]] = ("m", "m", "rad")

    def frames_T(self, p):
        N = p.shape[1]
        c, s = np.cos(p[2]), np.sin(p[2])
        r = np.zeros((3, N))
        r[0], r[1] = p[0], p[1]
        R = matrix_T([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]], N)
        J_r = np.zeros((3, 3, N))
        J_r[0, 0] = J_r[1, 1] = 1.0
        J_w = np.zeros((3, 3, N))
        J_w[2, 2] = 1.0
        return r, R, J_r, J_w


@dataclass(frozen=True)
class XYZ(PoseParameterisation):
    """Pure translation p = (x, y, z): r = p, R = I."""

    name: ClassVar[str] = "xyz"
    coordinates: ClassVar[tuple[str, ...]] = ("x", "y", "z")
    units: ClassVar[tuple[str, ...]] = ("m", "m", "m")

    def frames_T(self, p):
        N = p.shape[1]
        J_r = np.zeros((3, 3, N))
        J_r[0, 0] = J_r[1, 1] = J_r[2, 2] = 1.0
        return np.array(p, dtype=float), matrix_T(np.eye(3).tolist(), N), J_r, np.zeros((3, 3, N))


@dataclass(frozen=True)
class Schoenflies(PoseParameterisation):
    """Schoenflies motion p = (x, y, z, phi): r = (x, y, z), R = Rz(phi); omega = phi' Z."""

    name: ClassVar[str] = "xyz-phi"
    coordinates: ClassVar[tuple[str, ...]] = ("x", "y", "z", "phi")
    units: ClassVar[tuple[str, ...]] = ("m", "m", "m", "rad")

    def frames_T(self, p):
        N = p.shape[1]
        c, s = np.cos(p[3]), np.sin(p[3])
        R = matrix_T([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]], N)
        J_r = np.zeros((3, 4, N))
        J_r[0, 0] = J_r[1, 1] = J_r[2, 2] = 1.0
        J_w = np.zeros((3, 4, N))
        J_w[2, 3] = 1.0
        return np.array(p[:3], dtype=float), R, J_r, J_w


PARAMETERISATIONS: dict[str, type[PoseParameterisation]] = {
    cls.name: cls for cls in (ZBetaGamma, XYZFixedAngles, XYPhi, XYZ, Schoenflies)
}

class LocalXYZRxRyRz(PoseDescription):
    """x = (a, b, s, alpha, beta, gamma): R = Rx(alpha) Ry(beta) Rz(gamma), r = R (a, b, s) [m] (the
    position in the platform frame; a tricept's central leg fixes a = b = gamma = 0, r = R (0, 0, s)).

    r' = R (a', b', s') + omega x r, omega as :class:`~redkin.chains.XYZRxRyRz`.
    """

    coordinates = ("a", "b", "s", "alpha", "beta", "gamma")
    units = ("m", "m", "m", "rad", "rad", "rad")

    def frames(self, x):
        x = np.asarray(x, float)
        _, R, _, J_w6 = XYZRxRyRz().frames(x)
        r = np.einsum("...ij,...j->...i", R, x[..., :3])
        J_r6 = np.zeros(x.shape[:-1] + (3, 6))
        J_r6[..., :, :3] = R
        J_r6[..., :, 3:] = np.cross(J_w6[..., :, 3:], r[..., :, None], axis=-2)
        return r, R, J_r6, J_w6


#: 6-D pose descriptions a derived motion may name (``motion.description`` of a model file).
DESCRIPTIONS = {"xyz-RxRyRz": XYZRxRyRz, "local-xyz-RxRyRz": LocalXYZRxRyRz}


@dataclass(frozen=True, eq=False)
class DerivedPose(PoseParameterisation):
    """The platform motion derived from the legs (issue #10): a :class:`~redkin.chains.DerivedMotion`.

    p (..., n) are the motion's named independent coordinates of its 6-D description; the
    dependent ones (parasitic motion) follow from the loop closures of the constraining legs,
    batched over poses. A pose where the closures have no solution on the branch through the
    reference (off the motion manifold, or a constraint singularity) is data: status != 0 and
    r, R, J_r, J_w NaN there.
    """

    motion: DerivedMotion = None
    name: ClassVar[str] = "derived"

    def __post_init__(self):
        if not isinstance(self.motion, DerivedMotion):
            raise InputError(f"motion: expected a redkin.chains.DerivedMotion, got {type(self.motion).__name__}")

    @property
    def coordinates(self) -> tuple[str, ...]:  # type: ignore[override]
        return self.motion.independent

    @property
    def units(self) -> tuple[str, ...]:  # type: ignore[override]
        d = self.motion.description
        return tuple(d.units[d.coordinates.index(c)] for c in self.motion.independent)

    @property
    def description_name(self) -> str:
        return next(k for k, v in DESCRIPTIONS.items() if isinstance(self.motion.description, v))

    def solve_T(self, p, joints: bool = False):
        """p (n, N) -> r (3, N), R (3, 3, N), J_r, J_w (3, n, N), status (N,) int8 (chains.STATUS codes),
        and with ``joints`` the constraining legs' PoE coordinates, a tuple of (N, k_l) (NaN where status != 0)."""
        sol = self.motion.solve(p.T, joint_rates=False)
        bad = sol.status != 0
        out = []
        for x in (sol.r, sol.R, sol.J_r, sol.J_w):
            x = np.array(x, dtype=float)
            x[bad] = np.nan
            out.append(np.moveaxis(x, 0, -1))
        out.append(np.asarray(sol.status, dtype=np.int8))
        if joints:
            out.append(tuple(np.where(bad[:, None], np.nan, t) for t in sol.theta))
        return tuple(out)

    def frames_T(self, p):
        return self.solve_T(p)[:4]

    @property
    def fast(self) -> bool:
        """Whether :meth:`motion_T` has a pose-last accelerator: the Newton of :attr:`DerivedMotion.fast`
        (rail-link legs), the closed form of a tricept's central U-P leg (:func:`central_up_leg`) or of a
        planar motion (:attr:`planar`)."""
        return self.motion.fast or central_up_leg(self.motion) is not None or self.planar is not None

    @cached_property
    def planar(self):
        """The closed form of a planar motion (:func:`~redkin.chains.planar.planar_motion`: every chain's twists in
        the X-Y plane, so z, alpha, beta stay at the reference), or None; found once."""
        return planar_forms.planar_motion(self.motion)

    def motion_T(self, p):
        """The pose alone, pose-last, without joint values: the accelerator of :meth:`solve_T`
        (:meth:`DerivedMotion.solve_T`, :func:`central_up_motion_T` for a tricept's U-P leg, or
        :func:`~redkin.chains.planar.planar_motion_T` for a planar motion):
        p (n, N) -> r (3, N), R (3, 3, N), J_r, J_w (3, n, N) (NaN where status != 0), status (N,) int8."""
        if not self.motion.fast and central_up_leg(self.motion) is not None:
            return central_up_motion_T(self.motion, p)
        if not self.motion.fast and self.planar is not None:
            return planar_forms.planar_motion_T(self.planar, p)
        st = self.motion.solve_T(p)
        status = np.asarray(st.status, dtype=np.int8)
        bad = status != 0
        out = []
        for x in (st.r, st.R, st.J_r, st.J_w):
            x = np.array(x, dtype=float)
            x[..., bad] = np.nan
            out.append(x)
        return (*out, status)


#: The screw axes (omega, v) of a central U-P leg at the reference: U about base X then Y at the origin, P along Z.
CENTRAL_UP_SCREWS = np.array([[1.0, 0, 0, 0, 0, 0], [0, 1.0, 0, 0, 0, 0], [0, 0, 0, 0, 0, 1.0]])


def central_up_leg(motion: DerivedMotion):
    """The chain when ``motion`` is a tricept's: description local-xyz-RxRyRz, independent s, alpha,
    beta (any order), one constraining leg, a U at the base origin (axes X then Y) and a P along Z, the
    reference at alpha = beta = gamma = a = b = 0; else None. Its product of exponentials is
    Rx(theta_1) Ry(theta_2) Trans(Z (s_0 + theta_3)), so the derived motion is exactly
    a = b = gamma = 0: R = Rx(alpha) Ry(beta), r = R (0, 0, s) (docs/reference-machines.md, tricept-4UPS)."""
    if not (isinstance(motion.description, LocalXYZRxRyRz) and len(motion.chains) == 1
            and set(motion.independent) == {"s", "alpha", "beta"}):
        return None
    chain = motion.chains[0]
    ref = motion.reference
    if chain.n_coords != 3 or np.any(ref[[0, 1, 3, 4, 5]] != 0) or not np.allclose(chain.screw_axes, CENTRAL_UP_SCREWS, rtol=0, atol=1e-15):
        return None
    return chain


def central_up_motion_T(motion: DerivedMotion, p):
    """The derived motion of a tricept's central U-P leg in closed form (:func:`central_up_leg`), pose-last:
    p (n, N) in the order of ``motion.independent`` -> r (3, N) = s R e_z, R (3, 3, N) = Rx(alpha) Ry(beta),
    J_r, J_w (3, n, N): d/ds (R e_z, 0), d/dalpha (X x r, X), d/dbeta (Rx(alpha) Y x r, Rx(alpha) Y), status (N,)
    int8: 0, singular where cos beta = 0 (the U joint's axes aligned: a constraint singularity, as the
    general path's rank test), non_finite where p is not finite. NaN where status != 0."""
    from ..chains.solve import NON_FINITE, SINGULAR
    from ..core.rotations import cross

    p = np.asarray(p, dtype=float)
    k = {name: motion.independent.index(name) for name in ("s", "alpha", "beta")}
    s_, a_, b_ = p[k["s"]], p[k["alpha"]], p[k["beta"]]
    ca, sa, cb, sb = np.cos(a_), np.sin(a_), np.cos(b_), np.sin(b_)
    N = p.shape[1]
    zero, one = np.zeros(N), np.ones(N)
    c1 = np.stack((zero, ca, sa))  # Rx(alpha) Y
    c2 = np.stack((sb, -sa * cb, ca * cb))  # Rx(alpha) Ry(beta) Z
    R = np.stack((np.stack((cb, sa * sb, -ca * sb)), c1, c2), axis=1)
    r = s_ * c2
    J_r, J_w = np.zeros((3, 3, N)), np.zeros((3, 3, N))
    X = np.stack((one, zero, zero))
    J_r[:, k["s"]] = c2
    J_r[:, k["alpha"]], J_w[:, k["alpha"]] = cross(X, r, axis=0), X
    J_r[:, k["beta"]], J_w[:, k["beta"]] = cross(c1, r, axis=0), c1
    status = np.where(np.isfinite(p).all(axis=0), np.where(np.abs(cb) > 1e-10, 0, SINGULAR), NON_FINITE).astype(np.int8)
    bad = status != 0
    for x in (r, R, J_r, J_w):
        x[..., bad] = np.nan
    return r, R, J_r, J_w, status


def parameterisation_by_name(name: str) -> PoseParameterisation:
    """Look up an explicit pattern by its name (``"z-beta-gamma"``, ``"xyz-fixed-angles"``, ``"x-y-phi"``, ``"xyz"``, ``"xyz-phi"``)."""
    try:
        return PARAMETERISATIONS[name]()
    except (KeyError, TypeError):  # TypeError: an unhashable name such as a list
        raise InputError(
            f"parameterisation: unknown name {name!r}; expected one of {sorted(PARAMETERISATIONS)}"
        ) from None
