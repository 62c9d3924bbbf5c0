"""Reference machines written as chains: the geometry of docs/reference-machines.md and the paper's A.

Builders only (no file format yet): they give the tests, and later the model files, one
description of each machine's legs, its pose description and its independent coordinates.
Every leg is given at the reference configuration (the platform at ``reference``).
"""

from __future__ import annotations

import numpy as np

from .chain import Chain
from .closed_forms import distance_leg, planar_rr_leg, rail_link_leg
from .joints import Prismatic, Rigid, Universal
from .motion import DerivedMotion, XYZRxRyRz

X, Y, Z = np.eye(3)


def _circle(radius: float, degrees: float) -> np.ndarray:
    phi = np.radians(degrees)
    return radius * np.array([np.cos(phi), np.sin(phi), 0.0])


def prs_ups(z0: float = 0.45) -> tuple[DerivedMotion, tuple[Chain, ...]]:
    """3-PRS-UPS (docs/reference-machines.md): motion p = (z, alpha, beta), x, y, gamma parasitic; legs 1-3 PRS, leg 4 UPS."""
    home = (np.eye(3), np.array([0.0, 0.0, z0]))
    legs = []
    for i, deg in enumerate((90.0, 210.0, 330.0)):
        phi = np.radians(deg)
        legs.append(rail_link_leg(
            f"PRS {i + 1}", _circle(0.3, deg), Z, (-np.sin(phi), np.cos(phi), 0.0), 0.4, _circle(0.15, deg), *home, mode=-1.0,
        ))
    legs.append(distance_leg("UPS 4", "U", (0.0, -0.4, 0.0), (X, Y), "S", (0.0, -0.12, 0.0), (), *home))
    motion = DerivedMotion(XYZRxRyRz(), ("z", "alpha", "beta"), tuple(legs[:3]), (0.0, 0.0, z0, 0.0, 0.0, 0.0))
    return motion, tuple(legs)


def tricept(s0: float = 0.7) -> tuple[DerivedMotion, tuple[Chain, ...]]:
    """tricept-4UPS (docs/reference-machines.md): passive central U-P leg fixing R = Rx(alpha) Ry(beta), r = R (0, 0, s).

    The derived motion here uses p = (z, alpha, beta) of the x-y-z / Rx Ry Rz description
    (s = z / (cos alpha cos beta)); legs 1-4 are UPS with actuated lengths.
    """
    home = (np.eye(3), np.array([0.0, 0.0, s0]))
    central = Chain((Universal((0.0, 0.0, 0.0), (X, Y)), Prismatic(Z), Rigid()), *home, name="central", home_values=(0.0, 0.0, s0))
    legs = tuple(
        distance_leg(f"UPS {i + 1}", "U", _circle(0.4, deg), (X, Y), "S", _circle(0.15, deg), (), *home)
        for i, deg in enumerate((0.0, 90.0, 180.0, 270.0))
    )
    motion = DerivedMotion(XYZRxRyRz(), ("z", "alpha", "beta"), (central,), (0.0, 0.0, s0, 0.0, 0.0, 0.0))
    return motion, (central,) + legs


def rrr4(mode: float = 1.0) -> tuple[DerivedMotion, tuple[Chain, ...]]:
    """4-RRR (docs/reference-machines.md): planar, p = (x, y, gamma) (gamma = phi, R = Rz(phi)); actuated base revolutes."""
    legs = []
    for i, B in enumerate(((0.5, 0.5, 0.0), (-0.5, 0.5, 0.0), (-0.5, -0.5, 0.0), (0.5, -0.5, 0.0))):
        B = np.array(B)
        legs.append(planar_rr_leg(f"RRR {i + 1}", B, 0.45, 0.45, 0.1 * B / np.linalg.norm(B), mode=mode))
    motion = DerivedMotion(XYZRxRyRz(), ("x", "y", "gamma"), tuple(legs), np.zeros(6))
    return motion, tuple(legs)


def paper_machine(a1: float, a2: float, b1: float, b2: float, z0: float = 0.6) -> tuple[DerivedMotion, tuple[Chain, ...]]:
    """The paper's RPU-UPR-2UPU with the conventions' axes (conventions.md), reference (0, 0, z0), R = I.

    chains 1, 3: R at B_i about X, P, U at A_i with axes X then v; chains 2, 4: U at B_i with axes
    X then v, P, U at A_i with axes v then u (at the reference v = Y, u = X). Motion p = (z, alpha, beta)
    of x-y-z / Rx Ry Rz: the paper's (z_p, beta_p, gamma_p) = (z / cos alpha, alpha, beta).
    """
    home = (np.eye(3), np.array([0.0, 0.0, z0]))
    legs = (
        distance_leg("chain 1", "R", (0.0, b1, 0.0), (X,), "U", (0.0, a1, 0.0), (X, Y), *home),
        distance_leg("chain 2", "U", (-b2, 0.0, 0.0), (X, Y), "U", (-a2, 0.0, 0.0), (Y, X), *home),
        distance_leg("chain 3", "R", (0.0, -b1, 0.0), (X,), "U", (0.0, -a1, 0.0), (X, Y), *home),
        distance_leg("chain 4", "U", (b2, 0.0, 0.0), (X, Y), "U", (a2, 0.0, 0.0), (Y, X), *home),
    )
    motion = DerivedMotion(XYZRxRyRz(), ("z", "alpha", "beta"), legs, (0.0, 0.0, z0, 0.0, 0.0, 0.0))
    return motion, legs
