"""Compiled worst-best minimum of a batch of 3-D LFNI maps (paper Eq. 29), for the design search.

GFNI_d = min over window positions of max(map_d over the window): the separable sliding maximum
(axis 2, then 1, then 0; maxima are exact, so equal to ``workspace.sliding_worst`` bit for bit)
and its minimum, per design, with NaN counting as +inf. Compiled at first call (numba, cache=True).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange


@njit(cache=True, parallel=True)
def worst_best_min_3d(maps, w0, w1, w2):
    """(D,) min over window positions of the window max; maps (D, k0, k1, k2) float64."""
    D, k0, k1, k2 = maps.shape
    r0, r1, r2 = k0 - w0 + 1, k1 - w1 + 1, k2 - w2 + 1
    out = np.empty(D)
    for d in prange(D):
        a = np.empty((k0, k1, r2))
        for i in range(k0):
            for j in range(k1):
                for k in range(r2):
                    m = -np.inf
                    for t in range(w2):
                        v = maps[d, i, j, k + t]
                        if v != v:
                            v = np.inf
                        if v > m:
                            m = v
                    a[i, j, k] = m
        b = np.empty((k0, r1, r2))
        for i in range(k0):
            for j in range(r1):
                for k in range(r2):
                    m = a[i, j, k]
                    for t in range(1, w1):
                        if a[i, j + t, k] > m:
                            m = a[i, j + t, k]
                    b[i, j, k] = m
        best = np.inf
        for i in range(r0):
            for j in range(r1):
                for k in range(r2):
                    m = b[i, j, k]
                    for t in range(1, w0):
                        if b[i + t, j, k] > m:
                            m = b[i + t, j, k]
                    if m < best:
                        best = m
        out[d] = best
    return out


@njit(cache=True, error_model="numpy")
def window_max_3d(values, w0, w1, w2):
    """Every window's max (k0 - w0 + 1, k1 - w1 + 1, k2 - w2 + 1) of a 3-D map, NaN counting as +inf:
    ``workspace.sliding_worst`` (axis 0, then 1, then 2; maxima are exact: equal bit for bit). One
    thread: the grids it serves are small (the paper grid's 1215 samples), the call is what costs."""
    k0, k1, k2 = values.shape
    r0, r1, r2 = k0 - w0 + 1, k1 - w1 + 1, k2 - w2 + 1
    a = np.empty((r0, k1, k2))
    for i in range(r0):
        for j in range(k1):
            for k in range(k2):
                m = -np.inf
                for t in range(w0):
                    v = values[i + t, j, k]
                    if v != v:
                        v = np.inf
                    if v > m:
                        m = v
                a[i, j, k] = m
    out = np.empty((r0, r1, r2))
    for i in range(r0):
        for j in range(r1):
            for k in range(r2):
                m = -np.inf
                for t in range(w1):
                    for u in range(w2):
                        if a[i, j + t, k + u] > m:
                            m = a[i, j + t, k + u]
                out[i, j, k] = m
    return out
