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
from typing import ClassVar

import numpy as np

from .core.rotations import rot_x, rot_y, rot_z


@dataclass(frozen=True)
class PoseParameterisation:
    """Interface; subclasses implement :meth:`frames` (and name their coordinates)."""

    name: ClassVar[str]
    coordinates: ClassVar[tuple[str, ...]]
    units: ClassVar[tuple[str, ...]]  # "m" or "rad" per coordinate

    @property
    def n(self) -> int:
        """Number of generalised coordinates."""
        return len(self.coordinates)

    def frames(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Return ``(r (..., 3), R (..., 3, 3), J_r (..., 3, n), J_w (..., 3, n))`` at p (..., n)."""
        raise NotImplementedError

    def position(self, p: np.ndarray) -> np.ndarray:
        return self.frames(p)[0]

    def rotation(self, p: np.ndarray) -> np.ndarray:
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

    def frames(self, p):
        z, beta, gamma = p[..., 0], p[..., 1], p[..., 2]
        cb, sb = np.cos(beta), np.sin(beta)
        zero = np.zeros_like(z)
        one = np.ones_like(z)
        r = np.stack((zero, -z * sb, z * cb), axis=-1)  # Eq. (5)
        R = rot_x(beta) @ rot_y(gamma)  # Eq. (6)
        J_r = np.stack(  # Eq. (10)
            (
                np.stack((zero, zero, zero), -1),
                np.stack((-sb, -z * cb, zero), -1),
                np.stack((cb, -z * sb, zero), -1),
            ),
            axis=-2,
        )
        J_w = np.stack(  # Eq. (12): omega = beta' X + gamma' v, v = Rx(beta) e_y
            (
                np.stack((zero, one, zero), -1),
                np.stack((zero, zero, cb), -1),
                np.stack((zero, zero, sb), -1),
            ),
            axis=-2,
        )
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

    def frames(self, p):
        phi, theta, psi = p[..., 3], p[..., 4], p[..., 5]
        r = p[..., :3].copy()
        R = rot_z(psi) @ rot_y(theta) @ rot_x(phi)
        ct, st, cp, sp = np.cos(theta), np.sin(theta), np.cos(psi), np.sin(psi)
        zero = np.zeros_like(phi)
        J_r = np.zeros(p.shape[:-1] + (3, 6))
        J_r[..., 0, 0] = J_r[..., 1, 1] = J_r[..., 2, 2] = 1.0
        J_w = np.zeros(p.shape[:-1] + (3, 6))
        J_w[..., :, 3] = np.stack((cp * ct, sp * ct, -st), -1)  # Rz Ry X
        J_w[..., :, 4] = np.stack((-sp, cp, zero), -1)  # Rz Y
        J_w[..., 2, 5] = 1.0  # Z
        return r, R, J_r, J_w


PARAMETERISATIONS: dict[str, type[PoseParameterisation]] = {
    cls.name: cls for cls in (ZBetaGamma, XYZFixedAngles)
}


def parameterisation_by_name(name: str) -> PoseParameterisation:
    """Look up a parameterisation by its name (``"z-beta-gamma"``, ``"xyz-fixed-angles"``)."""
    try:
        return PARAMETERISATIONS[name]()
    except KeyError:
        raise ValueError(
            f"parameterisation: unknown name {name!r}; expected one of {sorted(PARAMETERISATIONS)}"
        ) from None
