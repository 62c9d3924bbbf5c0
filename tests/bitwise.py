"""Bit-for-bit comparison of a compiled kernel's output with the NumPy reference path's (test helper)."""

from __future__ import annotations

import numpy as np


def bit_equal(a, b) -> bool:
    """Equal shapes; integers and booleans equal with the same dtype; floats equal value for value, NaN at
    the same places and the same sign of zero."""
    a, b = np.asarray(a), np.asarray(b)
    if a.shape != b.shape:
        return False
    if a.dtype.kind != "f":
        return a.dtype == b.dtype and np.array_equal(a, b)
    number = ~np.isnan(a)
    return np.array_equal(a, b, equal_nan=True) and np.array_equal(np.signbit(a[number]), np.signbit(b[number]))


#: The fields of ``indices.LocalIndices`` the compiled kernels fill.
FIELDS = ["E", "E_dir", "lfni", "argmin", "reason_code"]


def both(model, P, **kw):
    """``indices.local_indices(model, P, **kw)`` on the NumPy reference path and on the compiled backend."""
    from redkin.analysis import indices
    from redkin.kernels import set_backend

    out = {}
    for name in ("numpy", "numba"):
        set_backend(name)
        out[name] = indices.local_indices(model, P, **kw)
    return out["numpy"], out["numba"]


def assert_threads_agree(model, P) -> None:
    """``indices.local_indices(model, P)`` on the compiled backend with one thread and with two, every field
    bit for bit (P above ``PARALLEL_MIN_POSES``: a parallel call)."""
    from redkin.analysis import indices
    from redkin.kernels import set_backend, set_threads

    set_backend("numba")
    out = []
    for k in (1, 2):
        set_threads(k)
        out.append(indices.local_indices(model, P))
    for field in FIELDS:
        assert bit_equal(getattr(out[0], field), getattr(out[1], field)), field
