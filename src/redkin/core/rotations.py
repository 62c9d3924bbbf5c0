"""Elementary rotations and the skew (cross-product) matrix, batched."""

from __future__ import annotations

import numpy as np


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product ``a x b`` of (..., 3) arrays (broadcasting).

    Written out component-wise: for the small last axis this is several
    times faster than ``np.cross``, which matters in the LFNI hot path.
    """
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack((a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0), axis=-1)


def skew(v: np.ndarray) -> np.ndarray:
    """Skew matrix ``[v x]`` (..., 3, 3) of v (..., 3), so that ``[v x] u = v x u``."""
    v = np.asarray(v, dtype=float)
    z = np.zeros(v.shape[:-1])
    x, y, w = v[..., 0], v[..., 1], v[..., 2]
    return np.stack(
        (np.stack((z, -w, y), -1), np.stack((w, z, -x), -1), np.stack((-y, x, z), -1)), axis=-2
    )


def _rotation(angle: np.ndarray, axis: int) -> np.ndarray:
    angle = np.asarray(angle, dtype=float)
    c, s = np.cos(angle), np.sin(angle)
    R = np.zeros(angle.shape + (3, 3))
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    R[..., axis, axis] = 1.0
    R[..., i, i] = c
    R[..., j, j] = c
    R[..., i, j] = -s
    R[..., j, i] = s
    return R


def rot_x(angle: np.ndarray) -> np.ndarray:
    """Rotation (..., 3, 3) about the x axis by ``angle`` (...) [rad]."""
    return _rotation(angle, 0)


def rot_y(angle: np.ndarray) -> np.ndarray:
    """Rotation (..., 3, 3) about the y axis by ``angle`` (...) [rad]."""
    return _rotation(angle, 1)


def rot_z(angle: np.ndarray) -> np.ndarray:
    """Rotation (..., 3, 3) about the z axis by ``angle`` (...) [rad]."""
    return _rotation(angle, 2)
