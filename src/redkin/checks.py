"""Input checks that turn bad input into errors naming the field and the expected form."""

from __future__ import annotations

import numpy as np


def float_array(value, field: str, shape_hint: str) -> np.ndarray:
    """``value`` as a float array, or ValueError naming ``field``."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{field}: expected numbers of shape {shape_hint}, got {value!r}") from None
    return arr


def finite_array(value, field: str, last: int | None, shape_hint: str, min_ndim: int = 1) -> np.ndarray:
    """A finite float array whose last axis has length ``last`` (if given)."""
    arr = float_array(value, field, shape_hint)
    if arr.ndim < min_ndim or (last is not None and arr.shape[-1] != last):
        raise ValueError(f"{field}: expected shape {shape_hint}, got shape {arr.shape}")
    bad = ~np.isfinite(arr)
    if bad.any():
        where = tuple(int(i) for i in np.argwhere(bad)[0])
        raise ValueError(
            f"{field}: {int(bad.sum())} non-finite value(s) (NaN or inf), first at index {where}; "
            "every entry must be a finite number"
        )
    return arr


def poses(p, parameterisation, field: str = "pose") -> np.ndarray:
    """Validate poses (..., n) for a parameterisation; names the coordinates in the error."""
    hint = f"(..., {parameterisation.n}) [{parameterisation.describe()}]"
    return finite_array(p, field, parameterisation.n, hint)


def vector3(value, field: str) -> np.ndarray:
    arr = finite_array(value, field, 3, "(3,) [m]")
    if arr.shape != (3,):
        raise ValueError(f"{field}: expected shape (3,) [m], got shape {arr.shape}")
    return arr


def interval(value, field: str, unit: str) -> np.ndarray:
    """A (2,) [lo, hi] with lo < hi."""
    arr = finite_array(value, field, 2, f"[lo, hi] [{unit}]")
    if arr.shape != (2,):
        raise ValueError(f"{field}: expected [lo, hi] [{unit}], got shape {arr.shape}")
    if not arr[0] < arr[1]:
        raise ValueError(f"{field}: expected lo < hi, got [{arr[0]}, {arr[1]}] [{unit}]")
    return arr


def legs_subset(legs, m: int, field: str = "legs") -> tuple[int, ...]:
    """Validate 0-based leg indices (distinct, in range), returned sorted."""
    try:
        idx = tuple(int(i) for i in legs)
    except (TypeError, ValueError):
        raise ValueError(f"{field}: expected a list of leg indices, got {legs!r}") from None
    if len(set(idx)) != len(idx) or any(i < 0 or i >= m for i in idx):
        raise ValueError(f"{field}: expected distinct leg indices in 0..{m - 1}, got {list(idx)}")
    return tuple(sorted(idx))
