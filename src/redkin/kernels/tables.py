"""The integer tables the compiled LFNI kernels take (:mod:`redkin.kernels.lfni`, :mod:`redkin.kernels.lfni_zbg`).

A counterpart subset S is a tuple of n leg indices (0-based); ``subsets`` (s, n) lists them. For n = 3
the kernels form J_be^-1 from the adjugate (Eq. 26's E(S) from leg-pair cross products), and these
tables say which leg pairs they need and where each subset finds its columns. Plain arrays in, plain
arrays out: every caller (the indices, the workspace maps, the design sweeps) builds them here.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np


def kernel_tables(theta, subsets) -> tuple:
    """The tables of the compiled LFNI kernels for actuator weights theta (m,) and 0-based subsets (s, n).

    n = 3: (w2 (s, 3) the squared weight of the leg of each adjugate column, unweighted (all w2 = 1),
    pairs (P, 2), columns (s, 3), legs (s, 3)) from :func:`pair_tables`; otherwise (theta (m,),
    legs (s, n)). Contiguous float64 / int64 arrays, as the kernels take them."""
    theta = np.ascontiguousarray(theta, float)
    legs = np.ascontiguousarray(subsets, np.int64)
    if legs.shape[1] != 3:
        return theta, legs
    pairs, columns, legs = pair_tables(tuple(map(tuple, subsets)))
    w2 = theta[legs] ** 2
    return w2, bool(np.all(w2 == 1.0)), pairs.astype(np.int64), columns.astype(np.int64), legs.astype(np.int64)


@lru_cache(maxsize=None)
def pair_tables(subsets: tuple[tuple[int, ...], ...]):
    """For n = 3: the leg pairs used by the subsets and, per subset (i, j, k), the pair that
    forms each adjugate column (jk, ik, ij), the leg weighting that column (i, j, k), and
    the pair jk of the determinant r_i . (r_j x r_k)."""
    pairs = sorted({p for i, j, k in subsets for p in ((j, k), (i, k), (i, j))})
    where = {p: c for c, p in enumerate(pairs)}
    columns = np.array([[where[(j, k)], where[(i, k)], where[(i, j)]] for i, j, k in subsets])
    return np.array(pairs), columns, np.array(subsets)
